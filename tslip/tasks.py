"""One task per command: a composed config becomes a validated ``Plan``, which then runs.

``plan(command, overrides)`` composes the command's primary config (``conf/<name>.yaml``)
with Hydra overrides and checks it against the command's settings table (``tslip.tables``,
same name) before the command's module is imported: a bad setting is refused before any
kernel, numpy or pandas loads. The module's ``plan(cfg)`` then makes the checks that need its
own code (the run folder against the config's hash, the apex above the touchdown height) and
returns the ``Plan``; nothing has been written yet. ``cli.py`` runs one plan;
``reproduce.py`` checks every stage first, then plans and runs them, through the same code.
"""

from __future__ import annotations

import importlib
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
    "report": ("report", "report"),
}
#: The commands a ``reproduce`` stage may run.
STAGES = ("sweep", "fixed-points", "simulate", "basin", "control")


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


def plan(command: str, overrides=(), cfg=None, **options) -> Plan:
    """The validated plan of ``command`` with Hydra ``overrides`` (or a ``cfg`` from
    ``check``); ``options`` go to the module's ``plan`` (the stride's command-line options)."""
    cfg = check(command, overrides) if cfg is None else cfg
    module = importlib.import_module(f".{COMMANDS[command][1]}", __package__)
    return module.plan(cfg, **options)


def settings_of(command: str):
    """The settings table of ``command`` (registered under its primary config's name)."""
    from .settings import all_tables

    return all_tables()[COMMANDS[command][0]].specs
