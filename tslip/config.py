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

    def hydra(overrides: list[str]) -> DictConfig:
        GlobalHydra.instance().clear()
        with initialize_config_dir(config_dir=str(config_dir()), version_base=None):
            return hydra_compose(config_name=name, overrides=overrides)

    for override in overrides:  # Hydra's own settings are not tslip's: none would take effect
        key = str(override).lstrip("+~").split("=", 1)[0]
        if key == "hydra" or key.startswith(("hydra.", "hydra/")):
            raise ConfigError(f"bad configuration: {override} sets Hydra itself, which tslip "
                              "does not use; no setting of tslip is named hydra")
    try:
        cfg = hydra(list(overrides))
    except Exception as exc:  # hydra and omegaconf raise many types; all are config errors
        raise ConfigError(f"bad configuration: {_culprit(hydra, list(overrides), exc)}") \
            from None
    OmegaConf.set_readonly(cfg, True)
    return cfg


def _culprit(hydra, overrides: list[str], exc: Exception) -> str:
    """Hydra's message, naming the first override that breaks the composition."""
    message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    for i, override in enumerate(overrides):
        try:
            hydra(overrides[:i + 1])
        except Exception:  # noqa: BLE001
            return message if override in message else f"{override}: {message}"
    return message


def plain(cfg: DictConfig) -> dict:
    """A composed config as plain containers, interpolations resolved (a bad one is a
    ``ConfigError``)."""
    try:
        return OmegaConf.to_container(cfg, resolve=True)
    except Exception as exc:  # noqa: BLE001 - omegaconf's interpolation errors
        raise ConfigError(f"bad configuration: {str(exc).strip().splitlines()[0]}") from None


def model_from(cfg: DictConfig) -> Model:
    """The validated ``Model`` of a composed config."""
    return Model.from_mapping(OmegaConf.to_container(cfg.model, resolve=True))


def tolerances_from(cfg: DictConfig) -> Tolerances:
    """The validated integrator ``Tolerances`` of a composed config."""
    return Tolerances.from_mapping(OmegaConf.to_container(cfg.integrator, resolve=True))
