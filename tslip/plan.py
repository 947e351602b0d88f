"""The plan of one command: its validated config, ready to run (``tslip.tasks``).

A light module (no kernel, numpy or pandas): the command modules build their ``Plan`` from
it, and ``tslip.tasks`` loads those modules, so nothing imports back up.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

#: command -> (primary config, which is also the name of its settings table; module with
#: ``plan(cfg, **options)``)
COMMANDS = {
    "stride": ("stride", "points"),
    "sweep": ("sweep", "sweep"),
    "fixed-points": ("fixed_points", "fixed_points"),
    "simulate": ("simulate", "simulation"),
    "basin": ("basin", "basin"),
    "control": ("control", "control_study"),
    "mass-sweep": ("mass_sweep", "mass_sweep"),
    "report": ("report", "report"),
}

@dataclass
class Plan:
    """A validated command, ready to run: nothing has been written yet."""

    command: str
    out: Path | None
    run: Callable[..., dict]            # run(progress meter or None) -> result
    done: Callable[[], bool]            # complete already, for this very config
    lines: Callable[[dict], list[str]]  # what the command prints about its result
    meter: str = "chunks"               # what its progress bar counts
    resolved: dict = field(default_factory=dict)


def check(command: str, overrides=()):
    """The composed config of ``command``, checked against its table (no kernel loads)."""
    from .config import compose, plain
    from .settings import check_table

    config_name, _ = COMMANDS[command]
    cfg = compose(config_name, list(overrides))
    check_table(config_name, plain(cfg), where="")
    return cfg
