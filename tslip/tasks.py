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

from .plan import COMMANDS, Plan, check  # noqa: F401  (the task API)

#: The commands a ``reproduce`` stage may run.
STAGES = ("sweep", "fixed-points", "simulate", "basin", "control", "mass-sweep")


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
