"""The gravity corrections of the approximate map, one spec each (chapter 5.3).

A method is its spec: the name used in configs, columns (``pe_<q>_<name>``) and the CLI, the
label and colour the report and figures use, and the equations it implements. The compiled
kernel (``tslip.approximation.corrected_rate``) computes method ``code``; adding a correction
is one entry here and one branch there. Pure data: importing it loads no kernel.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Method:
    name: str       # config, CLI and column name
    label: str      # for tables and legends
    colour: str     # matplotlib colour, the same in every figure
    equations: str  # where the thesis defines it
    code: int       # the kernel's branch


SPECS: tuple[Method, ...] = (
    Method("none", "No correction", "tab:red", "eqs. 5.5-5.8", 0),
    Method("saranli", "Saranlı", "tab:blue", "eqs. 5.17-5.19", 1),
    Method("arslan", "Arslan", "tab:green", "eqs. 5.20-5.22", 2),
)
METHODS: tuple[str, ...] = tuple(m.name for m in SPECS)
BY_NAME: dict[str, Method] = {m.name: m for m in SPECS}
LABELS: dict[str, str] = {m.name: m.label for m in SPECS}
COLOURS: dict[str, str] = {m.name: m.colour for m in SPECS}
#: Which pitch places the toe at the approximate touchdown (``approximation.touchdown_pitch``).
TOUCHDOWN_PITCH = ("touchdown", "apex")
