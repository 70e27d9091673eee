"""How the evaluation reports progress without printing: a factory of progress bars.

The library functions take ``progress``, a callable ``progress(label)`` returning a
context manager with ``update(done, total)``; the command layer passes
:class:`slipslide.progress.Progress`, the default draws nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any, Protocol


class Bar(Protocol):
    def update(self, done: float, total: float) -> None: ...


ProgressFactory = Callable[[str], AbstractContextManager[Any]]


class _Silent:
    def __init__(self, label: str) -> None:
        self.label = label

    def __enter__(self) -> _Silent:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def update(self, done: float, total: float) -> None:
        return None


def silent(label: str) -> _Silent:
    """A progress bar that draws nothing."""
    return _Silent(label)
