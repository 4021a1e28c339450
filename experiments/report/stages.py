"""Progress of the report pipeline: one line per stage, a tqdm bar on a terminal.

On a terminal (stderr is a tty) the stages advance a tqdm bar on stderr and
long stages show their own bars; otherwise each stage logs a start and an end
line with its wall time through :mod:`logging`, which is what a CI log keeps.
"""

from __future__ import annotations

import logging
import sys
import time
from contextlib import contextmanager

__all__ = ["Stages", "iterate"]

log = logging.getLogger("bridgelife.report")


def _tty() -> bool:
    return sys.stderr.isatty()


class Stages:
    """Stage timer and progress for a pipeline of ``names``."""

    def __init__(self, names: list[str], *, progress: bool | None = None):
        self.names = list(names)
        self.progress = _tty() if progress is None else bool(progress)
        self.times: dict[str, float] = {}
        self._bar = None
        if self.progress:
            from tqdm import tqdm

            self._bar = tqdm(total=len(self.names), desc="report", unit="stage", file=sys.stderr)

    @contextmanager
    def stage(self, name: str):
        k = self.names.index(name) + 1
        msg = f"[{k}/{len(self.names)}] {name}"
        if self._bar is not None:
            self._bar.set_postfix_str(name)
        else:
            log.info("%s ...", msg)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - t0
            self.times[name] = dt
            if self._bar is not None:
                self._bar.update(1)
            log.info("%s done in %.1f s", msg, dt)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def iterate(items, *, desc: str, progress: bool | None = None):
    """``items`` with a tqdm bar on a terminal, plain otherwise (logging each item)."""
    items = list(items)
    show = _tty() if progress is None else progress
    if show:
        from tqdm import tqdm

        yield from tqdm(items, desc=desc, file=sys.stderr, leave=False)
        return
    for i, it in enumerate(items):
        log.debug("%s %d/%d", desc, i + 1, len(items))
        yield it
