"""Property tests (hypothesis): geometry round trips and identities, and the grid/axis parser.

Inputs range widely (heights from centimetres to tens of metres, speeds to 100 m/s, axes of
up to thousands of values over many decades); every property asserts numbers.
"""

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tslip import geometry as G
from tslip.grid import AXES, AXIS_SPEC, Grid, grid_size
from tslip.settings import ConfigError, Interval, axis_count, axis_values

SETTINGS = settings(max_examples=300, deadline=None)  # the first call compiles (numba)
EPS = np.finfo(float).eps
TINY = 1e-300  # below this, subnormal round-off


def reals(low, high):
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


# --- geometry --------------------------------------------------------------------------------
@SETTINGS
@given(x=reals(-20, 20), z=reals(0.01, 20), xd=reals(-100, 100), zd=reals(-100, 100))
def test_cartesian_to_virtual_and_back(x, z, xd, zd):
    rv, rvd, thv, thvd = G.cartesian_to_virtual(x, z, xd, zd)
    assert rv == pytest.approx(math.hypot(x, z), rel=4 * EPS)
    assert -math.pi / 2 < thv < math.pi / 2  # the COM above the toe
    back = G.virtual_to_cartesian(rv, rvd, thv, thvd)
    size, speed = math.hypot(x, z), math.hypot(xd, zd)
    scale = speed * (1.0 + size / z)  # rv thvd c carries the conditioning of 1 / r
    for got, want, s in zip(back, (x, z, xd, zd), (size, size, scale, scale)):
        assert abs(got - want) <= 16 * EPS * (s + abs(want)) + TINY


@SETTINGS
@given(rv=reals(0.01, 20), rvd=reals(-100, 100), thv=reals(-3.1, 3.1), thvd=reals(-50, 50))
def test_virtual_to_cartesian_and_back(rv, rvd, thv, thvd):
    x, z, xd, zd = G.virtual_to_cartesian(rv, rvd, thv, thvd)
    rv2, rvd2, thv2, thvd2 = G.cartesian_to_virtual(x, z, xd, zd)
    speed = abs(rvd) + rv * abs(thvd)
    assert rv2 == pytest.approx(rv, rel=8 * EPS)
    assert thv2 == pytest.approx(thv, abs=8 * EPS)
    assert abs(rvd2 - rvd) <= 16 * EPS * speed + TINY
    assert abs(thvd2 - thvd) <= 16 * EPS * speed / rv + TINY


@SETTINGS
@given(x=reals(-5, 5), z=reals(-5, 5), theta=reals(-1.5, 1.5), d_hip=reals(0, 1))
def test_leg_angle_length_and_leg_body_angle(x, z, theta, d_hip):
    xh, zh = G.hip_position(x, z, theta, d_hip)
    r = G.leg_length(x, z, theta, d_hip)
    assume(r > 1e-3)
    alpha = G.leg_angle(x, z, theta, d_hip)
    assert xh == pytest.approx(x - d_hip * math.sin(theta), abs=4 * EPS * (abs(x) + d_hip))
    assert r == pytest.approx(math.hypot(xh, zh), rel=8 * EPS)
    # the hip sits at r (cos alpha, sin alpha) from the toe
    assert abs(r * math.cos(alpha) - xh) <= 8 * EPS * r
    assert abs(r * math.sin(alpha) - zh) <= 8 * EPS * r
    psi = G.leg_body_angle(x, z, theta, d_hip)
    assert psi == pytest.approx(alpha + theta + math.pi / 2, abs=8 * EPS * (1 + abs(psi)))


@SETTINGS
@given(alpha=reals(0.05, math.pi - 0.05), theta=reals(-1.5, 1.5), r0=reals(0.2, 10),
       frac=reals(0, 0.9))
def test_touchdown_places_the_leg_at_rest_length_and_angle(alpha, theta, r0, frac):
    d_hip = frac * r0
    x, z = G.touchdown_com(alpha, theta, r0, d_hip)
    assert G.leg_length(x, z, theta, d_hip) == pytest.approx(r0, rel=32 * EPS)
    assert G.leg_angle(x, z, theta, d_hip) == pytest.approx(alpha, abs=32 * EPS)
    # the hip's height is r0 sin(alpha): the touchdown event z_hip = r0 sin(alpha)
    assert z - d_hip * math.cos(theta) == pytest.approx(r0 * math.sin(alpha),
                                                        abs=8 * EPS * (r0 + d_hip))
    thv = G.virtual_touchdown_angle(alpha, theta, r0, d_hip)
    assert thv == pytest.approx(math.atan2(-x, z), abs=4 * EPS)
    assume(z > 1e-6)
    assert thv == pytest.approx(G.cartesian_to_virtual(x, z, 0.0, 0.0)[2], abs=4 * EPS)


# --- the axis parser -------------------------------------------------------------------------
WIDE = Interval(-1e7, 1e7)


@st.composite
def ranges(draw):
    """(start, stop, step, count) of a start/stop/step axis whose stop falls between values."""
    step = draw(st.sampled_from([1e-4, 1e-3, 0.025, 0.1, 0.5, 1.0, 2.0, 12.5, 1e3]))
    start = round(draw(reals(-1e4, 1e4)), 4)
    count = draw(st.integers(1, 2000))
    slack = draw(reals(0, 0.999))  # the stop may lie anywhere before the next value
    return start, start + (count - 1 + slack) * step, step, count


@SETTINGS
@given(spec=ranges())
def test_a_range_has_its_count_in_order(spec):
    start, stop, step, count = spec
    node = {"start": start, "stop": stop, "step": step}
    values = axis_values("ax", node, WIDE)
    assert len(values) == count == axis_count(node)
    assert values[0] == pytest.approx(start, abs=1e-12)
    assert all(b > a for a, b in zip(values, values[1:]))
    spacing = np.diff(values)
    np.testing.assert_allclose(spacing, step, rtol=0, atol=1e-9 * max(1.0, abs(stop)))
    assert values[-1] <= stop + 1e-9 * step + 1e-12


@SETTINGS
@given(values=st.lists(reals(-1e6, 1e6), min_size=1, max_size=50, unique=True))
def test_a_list_keeps_its_values_and_order(values):
    for spec in (values, {"values": values}):
        got = axis_values("ax", spec, WIDE)
        assert got == tuple(float(v) for v in values)
        assert axis_count(spec) == len(values)


@SETTINGS
@given(start=reals(-1e4, 1e4), span=reals(1e-6, 1e4), step=reals(1e-6, 1e3))
def test_an_inverted_range_or_a_bad_step_is_refused(start, span, step):
    with pytest.raises(ConfigError, match="inverted"):
        axis_values("ax", {"start": start, "stop": start - span, "step": step}, WIDE)
    for bad in (0.0, -step, math.nan, math.inf):
        with pytest.raises(ConfigError, match="ax"):
            axis_values("ax", {"start": start, "stop": start + span, "step": bad}, WIDE)


@SETTINGS
@given(count=st.integers(2, 10**12), cap=st.integers(1, 10**6))
def test_a_range_over_its_cap_is_refused_with_its_count(count, cap):
    assume(count > cap)
    node = {"start": 0.0, "stop": float(count - 1), "step": 1.0}
    with pytest.raises(ConfigError, match=f"{count:,} values"):
        axis_values("ax", node, Interval(0.0, 1e13), max_count=cap)


@SETTINGS
@given(values=st.lists(reals(-100, 100), min_size=1, max_size=20),
       bad=st.sampled_from([math.nan, math.inf, -math.inf, 1e9, "abc", None, True]))
def test_a_bad_value_or_an_empty_or_repeated_list_is_refused(values, bad):
    with pytest.raises(ConfigError, match="ax"):
        axis_values("ax", [*values, bad], Interval(-1e3, 1e3))
    with pytest.raises(ConfigError, match="repeats"):
        axis_values("ax", [*values, values[0]], Interval(-1e3, 1e3))
    with pytest.raises(ConfigError, match="empty"):
        axis_values("ax", {"values": []}, Interval(-1e3, 1e3))


# --- the grid --------------------------------------------------------------------------------
def axis_lists(name):
    _, _, interval = AXIS_SPEC[name]
    low = interval.low if interval.closed_low else interval.low + 1e-3
    return st.lists(reals(low, interval.high), min_size=1, max_size=3, unique=True)


@settings(max_examples=100, deadline=None)
@given(axes=st.fixed_dictionaries({a: axis_lists(a) for a in AXES}),
       chunk=st.integers(1, 300))
def test_a_grid_enumerates_the_product_of_its_axes_in_order(axes, chunk):
    raw = {a: {"values": v} for a, v in axes.items()}
    grid = Grid.from_config(raw)
    assert grid.shape == tuple(len(axes[a]) for a in AXES)
    assert grid.size == math.prod(grid.shape) == grid_size(raw)
    cols = grid.points(0, grid.size)
    assert list(cols["idx"]) == list(range(grid.size))
    for k, combo in enumerate(itertools.product(*(axes[a] for a in AXES))):
        for a, v in zip(AXES, combo):
            assert cols[a][k] == v * AXIS_SPEC[a][1]
    spans = grid.chunks(chunk)
    assert spans[0][0] == 0 and spans[-1][1] == grid.size
    assert all(b[0] == a[1] for a, b in zip(spans, spans[1:]))
    assert all((stop - start) % grid.block == 0 for start, stop in spans)
    some = spans[len(spans) // 2]
    part = grid.points(*some)
    np.testing.assert_array_equal(part["z"], cols["z"][some[0]:some[1]])


@given(st.integers(0, 5000), st.integers(1, 64))
def test_row_blocks_cover_the_rows_in_order(n, threads):
    from tslip.parallel import MIN_ROWS_PER_THREAD, row_blocks

    blocks = row_blocks(n, threads)
    assert blocks[0].start == 0 and blocks[-1].stop == n
    assert all(a.stop == b.start for a, b in zip(blocks, blocks[1:]))
    assert len(blocks) <= max(1, threads)
    assert len(blocks) == 1 or min(b.stop - b.start for b in blocks) >= MIN_ROWS_PER_THREAD - 1


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(max_size=8)
    | st.floats(allow_nan=False, allow_infinity=False),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                 max_size=4),
    max_leaves=30)


@given(st.dictionaries(st.text(max_size=6), JSON | st.lists(
    st.dictionaries(st.text(max_size=6), JSON, max_size=4), max_size=5), max_size=6))
def test_manifest_json_reads_back_as_written(obj):
    """store.json_text (one line per chunk record) is JSON that reads back to the same
    object, key order included."""
    import json

    from tslip.store import json_text

    text = json_text(obj)
    back = json.loads(text)
    assert back == obj and json.dumps(back) == json.dumps(obj)
    lists = [v for v in obj.values() if isinstance(v, list) and v
             and all(isinstance(e, dict) for e in v)]
    assert len(text.splitlines()) >= sum(len(v) for v in lists)
