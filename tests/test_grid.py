"""Grids: lazy expansion, the Table 6.1 count, chunks, and rejected grids."""

import itertools
import math

import numpy as np
import pytest

from tslip import ConfigError
from tslip import config as C
from tslip.grid import AXES, Grid


def _grid(name, *overrides):
    from omegaconf import OmegaConf

    cfg = C.compose("sweep", [f"grid={name}", *overrides])
    return Grid.from_config(OmegaConf.to_container(cfg.grid, resolve=True))


def test_table6_1_has_5_25_million_points_without_materializing():
    g = _grid("table6_1")
    assert g.shape == (40, 5, 21, 2, 25, 25)
    assert g.size == 5_250_000
    assert g.axes[0].values[0] == 1.1 and g.axes[0].values[-1] == 5.0
    assert g.axes[5].values[0] == -0.4 and g.axes[5].values[-1] == 0.2
    last = g.points(g.size - 1, g.size)
    assert last["z"][0] == 5.0 and last["kv"][0] == 32000.0
    assert last["theta"][0] == pytest.approx(math.radians(10.0))


def test_points_follow_the_product_order():
    g = _grid("smoke")
    cols = g.points(0, g.size)
    expected = list(itertools.product(*(a.si() for a in g.axes)))
    got = list(zip(*(cols[a] for a in AXES)))
    np.testing.assert_array_equal(np.array(got), np.array(expected))
    mid = g.points(7, 19)
    np.testing.assert_array_equal(mid["idx"], np.arange(7, 19))
    np.testing.assert_array_equal(mid["z"], cols["z"][7:19])


def test_chunks_cover_the_grid_in_whole_blocks():
    g = _grid("ci")
    chunks = g.chunks(1000)
    assert chunks[0][0] == 0 and chunks[-1][1] == g.size
    assert all(a[1] == b[0] for a, b in zip(chunks, chunks[1:]))
    assert all(s % g.block == 0 for s, _ in chunks)


def test_ci_grid_spans_every_table6_1_range():
    ci, full = _grid("ci"), _grid("table6_1")
    assert 1000 <= ci.size <= 10000
    for a, b in zip(ci.axes, full.axes):
        assert (min(a.values), max(a.values)) == (min(b.values), max(b.values))


@pytest.mark.parametrize("override,needle", [
    ("grid.kv.step=0", "step must be positive"),
    ("grid.z.stop=0.5", "inverted"),
    ("+grid.mass=1", "unknown setting"),
    ("grid.kv.start=-8", "outside"),
    ("grid.thetadot.values=[]", "empty"),
])
def test_bad_grids_are_rejected(override, needle):
    with pytest.raises(ConfigError, match=needle):
        _grid("ci", override)


def test_overrides_change_the_grid():
    assert _grid("ci", "grid.kv.step=4").shape[4] == 7
