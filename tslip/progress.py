"""Progress meters: strategy objects handed to long loops, which never print themselves."""

from __future__ import annotations

import sys
from typing import Protocol


class ProgressMeter(Protocol):
    """What a loop tells its meter: the total, each finished piece, the end."""

    def start(self, total: int, done: int = 0) -> None: ...

    def advance(self, n: int) -> None: ...

    def close(self) -> None: ...


class NoProgress:
    """A meter that shows nothing (not a terminal, or ``--no-progress``)."""

    def start(self, total: int, done: int = 0) -> None:
        pass

    def advance(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


class RichProgress:
    """A rich progress bar with points/s and the time left."""

    def __init__(self, description: str = "points") -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn(f"[bold]{description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), transient=False,
            console=Console(stderr=True),
        )
        self._task = None
        self._done0 = 0

    def start(self, total: int, done: int = 0) -> None:
        self._progress.start()
        self._done0 = done
        self._task = self._progress.add_task("", total=total, completed=done, rate="")

    def advance(self, n: int) -> None:
        self._progress.advance(self._task, n)
        task = self._progress.tasks[0]
        elapsed = task.elapsed or 0.0
        if elapsed > 0:
            rate = (task.completed - self._done0) / elapsed
            self._progress.update(self._task, rate=f"{rate:,.0f} points/s")

    def close(self) -> None:
        self._progress.stop()


def default_meter(enabled: bool = True, description: str = "points") -> ProgressMeter:
    """A rich bar when enabled and stderr is a terminal, otherwise nothing."""
    if enabled and sys.stderr.isatty():
        return RichProgress(description)
    return NoProgress()
