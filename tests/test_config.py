"""Configs: every config composes; every declared constraint is enforced (one common test)."""


import pytest

from tslip import ConfigError, Model
from tslip import config as C


def _group_options(group):
    return sorted(p.stem for p in (C.config_dir() / group).glob("*.yaml"))


@pytest.mark.parametrize("name", C.config_names())
def test_every_primary_config_composes_with_every_option(name):
    cfg = C.compose(name)
    if "model" not in cfg:
        assert len(cfg) > 0
        return
    for model in _group_options("model"):
        cfg = C.compose(name, [f"model={model}"])
        assert C.model_from(cfg).name == model
        C.tolerances_from(cfg)


@pytest.mark.parametrize("grid", _group_options("grid"))
def test_every_grid_makes_valid_sweep_settings(grid):
    from tslip.sweep import settings_from

    settings = settings_from(C.compose("sweep", [f"grid={grid}"]))
    assert settings.grid.size >= 1


def test_model_configs_hold_table_2_2():
    for model in _group_options("model"):
        m = C.model_from(C.compose("stride", [f"model={model}"]))
        assert (m.m, m.J, m.g, m.d_hip, m.r0, m.k) == (80.0, 5.0, 9.8, 0.1, 1.0, 20000.0)


def test_cross_constraint_and_unknown_keys():
    with pytest.raises(ConfigError, match="r0"):
        Model(r0=0.1, d_hip=0.2)
    with pytest.raises(ConfigError, match="unknown setting"):
        Model.from_mapping({"m": 80.0, "mass": 3})
    with pytest.raises(ConfigError, match="Could not override"):
        C.compose("stride", ["model.mass=3"])
    with pytest.raises(ConfigError):
        C.compose("stride", ["model=nonexistent"])
    with pytest.raises(ConfigError, match="must be a number"):
        C.model_from(C.compose("stride", ["model.m=heavy"]))


def test_overrides_reach_the_model():
    m = C.model_from(C.compose("stride", ["model=cpp", "model.k=15000", "model.damping=20"]))
    assert (m.name, m.k, m.damping) == ("cpp", 15000.0, 20.0)


@pytest.mark.parametrize("name", C.config_names())
def test_every_plain_setting_can_be_set_on_the_command_line(name):
    """key=value works for every top-level scalar setting of every command: a setting named
    like a config group (conf/<group>/) would be taken for that group and refused by Hydra
    (as `tslip report validity=physical` was)."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(C.compose(name), resolve=True)
    groups = {p.name for p in C.config_dir().iterdir() if p.is_dir() and not p.name.startswith("_")}
    scalars = {k: v for k, v in cfg.items() if not isinstance(v, (dict, list))}
    assert not set(scalars) & groups
    for key, value in scalars.items():
        text = "null" if value is None else str(value).lower() if isinstance(value, bool) else value
        assert C.compose(name, [f"{key}={text}"])[key] == value, key
