"""One common test walks every settings table (``tslip.settings.TABLES``).

Each table's own config composes and passes; every declared setting refuses each value a user
could get wrong (a wrong type, NaN, infinity, a value past either end of its range, an unknown
choice, an empty range) with a ``ConfigError`` naming the setting; an unknown key is refused.
"""

import math

import pytest

from tslip import config as C
from tslip.settings import ConfigError, Spec, all_tables, check_table

TABLES = all_tables()


def example(name, tmp_path):
    """The table's node of its own composed config (a valid example); settings that must name
    an existing file or folder get one."""
    from omegaconf import OmegaConf

    table = TABLES[name]
    if table.example is not None:
        return dict(table.example)
    cfg = OmegaConf.to_container(C.compose(table.config), resolve=True)
    for part in filter(None, table.node.split(".")):
        cfg = cfg[part]
    for key, spec in table.specs.items():
        if spec.kind == "dir" and cfg.get(key) is not None:
            cfg[key] = str(tmp_path)
        if spec.kind == "out" and cfg.get(key) is not None:
            cfg[key] = str(tmp_path / "out")
    if name == "report":  # its run folder must hold a sweep's manifest
        (tmp_path / "manifest.json").write_text(
            '{"kind": "sweep", "config_hash": "0", "chunks": [], "complete": true, "n_chunks": 0}')
    return cfg


def bad_values(spec: Spec, tmp_file) -> list:
    bad = [] if spec.optional else [None]
    iv = spec.interval
    if spec.kind in ("real", "whole", "vector"):
        numbers = [math.nan, math.inf, -math.inf]
        if math.isfinite(iv.low) and iv.low > -1e299:
            numbers.append(iv.low - 1.0 if iv.closed_low else iv.low)
        if math.isfinite(iv.high) and iv.high < 1e299:
            numbers.append(iv.high + 1.0 if iv.closed_high else iv.high)
        if spec.kind == "vector":
            return bad + ["abc", [1.0] * (spec.length + 1)] + [[v] * spec.length
                                                               for v in numbers]
        bad += ["abc", True] + numbers
        if spec.kind == "whole":
            bad.append(1.5)
        return bad
    if spec.kind == "flag":
        return bad + ["yes", 1]
    if spec.kind == "choice":
        return bad + ["no-such-choice", 3.0]
    if spec.kind == "subset":
        return bad + ["abc", [spec.choices[0], spec.choices[0]], ["no-such-choice"], [6]]
    if spec.kind == "text":
        return bad + ["", 3]
    if spec.kind == "out":
        return bad + ["", 3, str(tmp_file / "below-a-file")]
    if spec.kind in ("file", "dir"):
        return bad + ["", "/no/such/path/anywhere"]
    if spec.kind == "axis":
        return bad + ["abc", {"values": []}, {"start": 1.0, "stop": 0.0, "step": 0.1},
                      {"start": 0.0, "stop": 1.0, "step": 0.0}, {"values": ["a"]},
                      {"start": 0.0, "stop": 1e9, "step": 1e-9}]
    if spec.kind in ("group", "mapping"):
        return bad + [3, "abc"]
    if spec.kind == "overrides":
        return bad + ["x=1", [3]]
    raise AssertionError(spec.kind)


def test_tables_are_registered():
    assert {"model", "integrator"} <= set(TABLES)
    for table in TABLES.values():
        assert table.config in C.config_names(), table.name
        for key, spec in table.specs.items():
            assert isinstance(spec, Spec), (table.name, key)


@pytest.mark.parametrize("name", sorted(TABLES))
def test_every_setting_refuses_every_bad_value(name, tmp_path):
    node = example(name, tmp_path)
    check_table(name, node)
    tmp_file = tmp_path / "a-file"
    tmp_file.write_text("")
    for key, spec in TABLES[name].specs.items():
        for bad in bad_values(spec, tmp_file):
            with pytest.raises(ConfigError, match=key):
                check_table(name, {**node, key: bad})
    with pytest.raises(ConfigError, match="unknown setting"):
        check_table(name, {**node, "no_such_setting": 1})
