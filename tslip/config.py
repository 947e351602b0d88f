"""Hydra configs: compose ``conf/<command>.yaml`` with command-line overrides.

Every failure (unknown key, unknown group option, unparsable override, a value outside its
constraint) becomes a ``ConfigError`` with a one-line message, raised before any work starts.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from .model import ConfigError, Model, Tolerances


def config_dir() -> Path:
    """The directory holding the Hydra configs (``conf/``, installed as ``tslip.conf``)."""
    return Path(str(resources.files("tslip.conf")))


def config_names() -> list[str]:
    """Primary configs, one per command."""
    return sorted(p.stem for p in config_dir().glob("*.yaml"))


def compose(name: str, overrides: list[str] | tuple[str, ...] = ()) -> DictConfig:
    """Compose primary config ``name`` with Hydra overrides such as ``model.kv=15000``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir()), version_base=None):
            cfg = hydra_compose(config_name=name, overrides=list(overrides))
    except Exception as exc:  # hydra and omegaconf raise many types; all are config errors
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"bad configuration: {message}") from None
    OmegaConf.set_readonly(cfg, True)
    return cfg


def model_from(cfg: DictConfig) -> Model:
    """The validated ``Model`` of a composed config."""
    return Model.from_mapping(OmegaConf.to_container(cfg.model, resolve=True))


def tolerances_from(cfg: DictConfig) -> Tolerances:
    """The validated integrator ``Tolerances`` of a composed config."""
    return Tolerances.from_mapping(OmegaConf.to_container(cfg.integrator, resolve=True))


def jobs_and_out(raw: dict) -> tuple[int, Path]:
    """The ``n_jobs`` (a whole number >= 1) and ``out`` folder of a composed config."""
    n_jobs = raw.get("n_jobs", 1)
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ConfigError(f"n_jobs must be a whole number >= 1, got {n_jobs!r}")
    if not raw.get("out"):
        raise ConfigError("out must name a folder")
    return n_jobs, Path(str(raw["out"]))
