"""One task per command: a composed config becomes a validated ``Plan``, which then runs.

``plan(command, overrides)`` composes the command's primary config (``conf/<name>.yaml``)
with Hydra overrides and hands it to that command's module, whose ``plan(cfg)`` checks every
setting against its table (``tslip.settings``) and refuses a bad one before anything is
written. ``cli.py`` runs one plan; ``reproduce.py`` plans every stage of a preset first and
then runs them, so both go through the same code.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

#: command -> (primary config, module with ``plan(cfg)``)
COMMANDS = {
    "sweep": ("sweep", "sweep"),
    "fixed-points": ("fixed_points", "fixed_points"),
    "simulate": ("simulate", "simulation"),
    "basin": ("basin", "basin"),
    "mass-sweep": ("mass_sweep", "mass_sweep"),
    "report": ("report", "report"),
}


@dataclass
class Plan:
    """A validated command, ready to run: nothing has been written yet."""

    command: str
    out: Path
    run: Callable[..., dict]            # run(progress meter or None) -> result
    done: Callable[[], bool]            # complete already, for this very config
    lines: Callable[[dict], list[str]]  # what the command prints about its result
    meter: str = "chunks"               # what its progress bar counts
    resolved: dict = field(default_factory=dict)


def plan(command: str, overrides=()) -> Plan:
    """The validated plan of ``command`` with Hydra ``overrides``."""
    from .config import compose

    config_name, module = COMMANDS[command]
    cfg = compose(config_name, list(overrides))
    return importlib.import_module(f".{module}", __package__).plan(cfg)
