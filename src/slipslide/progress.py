"""A small progress bar on stderr for work longer than a couple of seconds.

It draws only when stderr is a terminal (or ``SLIPSLIDE_PROGRESS=1``) and only after
the work has run for ``delay_s``, so quick runs and logs stay clean.
"""

from __future__ import annotations

import os
import sys
import time
from types import TracebackType


def on_terminal() -> bool:
    """Whether progress and notes about slow work go to stderr: a terminal, or
    ``SLIPSLIDE_PROGRESS=1``."""
    return sys.stderr.isatty() or os.environ.get("SLIPSLIDE_PROGRESS") == "1"


class Progress:
    """``with Progress("label") as bar: bar.update(done, total)``."""

    def __init__(self, label: str, *, delay_s: float = 1.0) -> None:
        self.label = label
        self.delay_s = delay_s
        self.start = time.monotonic()
        self.enabled = on_terminal()
        self.drawn = False
        self._last = 0.0

    def __enter__(self) -> Progress:
        return self

    def update(self, done: float, total: float, detail: str = "") -> None:
        """Draw ``done`` of ``total``; ``detail`` (e.g. ``"3/40 logs"``) follows the bar."""
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.start < self.delay_s or (now - self._last < 0.1 and done < total):
            return
        self._last = now
        frac = 0.0 if total <= 0 else min(1.0, done / total)
        width = 30
        filled = int(frac * width)
        elapsed = now - self.start
        eta = elapsed * (1 - frac) / frac if frac > 0 else 0.0
        sys.stderr.write(
            f"\r{self.label}: [{'#' * filled}{'.' * (width - filled)}] {frac:5.1%} "
            f"{detail + ', ' if detail else ''}{elapsed:5.1f} s, ~{eta:4.0f} s left"
            + ("\x1b[K" if detail else "")  # the detail may shrink: clear the line's end
        )
        sys.stderr.flush()
        self.drawn = True

    def note(self, line: str) -> None:
        """Write ``line`` on stderr above the bar (the bar is drawn again at the next
        update)."""
        sys.stderr.write(("\r\x1b[K" if self.drawn else "") + line + "\n")
        sys.stderr.flush()
        self._last = 0.0

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.drawn:
            sys.stderr.write("\n")
            sys.stderr.flush()
