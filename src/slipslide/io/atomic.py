"""Write-then-rename, so a failed or interrupted run never clobbers an existing output.

* :func:`atomic_path` writes into a temporary file of the target's name in a hidden
  folder beside it (the file created with mode 0666 less the umask, as the finished file
  should be) and renames it onto the target on success only.
* :func:`all_or_nothing` makes every write inside it wait: the temporaries are renamed
  together when the block ends without an error, and all removed otherwise, so a run
  with several outputs replaces none of them unless all are written.
* :func:`removed_on_signal` (the command line's main) handles SIGINT and SIGTERM on a
  thread of their own: the temporaries are removed and the process exits with 130 or 143
  at once, even while the main thread is inside pyarrow or a compiled loop. What other
  processes write for this one (a batch's Dask workers) a caller removes in a hook of
  :func:`on_interrupt`, run first.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

from slipslide.errors import InputError

#: Temporary files not yet renamed or removed (what a signal removes).
_live: set[Path] = set()
_lock = threading.Lock()
#: The (temporary, target) pairs of the innermost :func:`all_or_nothing`, or None.
_pending: list[tuple[Path, Path]] | None = None
#: What :func:`remove_temporaries` calls before it exits (:func:`on_interrupt`).
_hooks: list[Callable[[], None]] = []


#: The name of a hidden temporary beside an output ``NAME``: :func:`_temporary`'s
#: ``.NAME.XXXXXXXX.part`` or :func:`scratch_folder`'s ``.NAME.XXXXXXXX.tmp``
_TEMPORARY = re.compile(r"^\.(.+)\.[0-9a-f]{8}\.(?:part|tmp)$")


def temporary_of(name: str) -> str | None:
    """The output's name a hidden temporary named ``name`` was made beside (None: not
    one of this module's temporaries)."""
    match = _TEMPORARY.match(name)
    return match.group(1) if match else None


def _temporary(target: Path) -> Path:
    """A new empty file named like ``target`` in a new hidden folder beside it.

    The folder (``.NAME.XXXXXXXX.part``) is what :func:`remove_temporaries` removes: once
    it is gone, a writer that opens its file by name again cannot re-create it.
    """
    folder = target.parent if str(target.parent) else Path(".")
    for _ in range(100):
        box = folder / f".{target.name}.{secrets.token_hex(4)}.part"
        try:
            with _lock:  # created and registered at once: a signal removes it or nothing
                os.mkdir(box, 0o700)
                _live.add(box)
                fd = os.open(box / target.name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            _remove(box / target.name)
            exc.filename = str(target)  # name the file the user asked for
            raise
        os.close(fd)
        return box / target.name
    raise FileExistsError(f"cannot create a temporary file beside {target}")


def scratch_folder(near: Path) -> Path:
    """A new hidden folder beside ``near`` for temporary work files (``.NAME.XXXXXXXX.tmp``),
    removed like the temporaries on SIGINT/SIGTERM; :func:`remove_scratch` removes it."""
    folder = near.parent if str(near.parent) else Path(".")
    for _ in range(100):
        box = folder / f".{near.name}.{secrets.token_hex(4)}.tmp"
        try:
            with _lock:
                os.mkdir(box, 0o700)
                _live.add(box)
        except FileExistsError:
            continue
        except OSError as exc:
            exc.filename = str(near)  # name the file the user asked for
            raise
        return box
    raise FileExistsError(f"cannot create a temporary folder beside {near}")


def remove_scratch(box: Path) -> None:
    """Remove a folder of :func:`scratch_folder` and everything in it."""
    with _lock:
        _wipe(box)
        _live.discard(box)


def _remove(tmp: Path) -> None:
    with _lock:
        _wipe(tmp.parent)
        _live.discard(tmp.parent)


def _wipe(box: Path) -> None:
    """Remove a temporary folder and what is in it, also if a writer adds to it meanwhile."""
    for _ in range(100):
        with contextlib.suppress(FileNotFoundError):
            for inner in box.iterdir():
                with contextlib.suppress(FileNotFoundError):
                    inner.unlink()
        try:
            box.rmdir()
        except FileNotFoundError:
            return
        except OSError:
            continue  # a file appeared in between
        return


def _rename(tmp: Path, target: Path) -> None:
    try:
        os.replace(tmp, target)
    except OSError as exc:
        _remove(tmp)
        exc.filename = str(target)
        raise
    _remove(tmp)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success only."""
    target = Path(path)
    tmp = _temporary(target)
    try:
        yield tmp
    except BaseException as exc:
        _remove(tmp)
        if isinstance(exc, OSError) and exc.filename in (None, str(tmp)):
            exc.filename = str(target)
        raise
    if _pending is None:
        _rename(tmp, target)
        return
    if any(t.resolve() == target.resolve() for _, t in _pending):
        _remove(tmp)
        raise InputError("is written twice in one run", file=str(target))
    _pending.append((tmp, target))


@contextlib.contextmanager
def all_or_nothing() -> Iterator[None]:
    """Defer the renames of every atomic write inside the block until it succeeds."""
    global _pending
    outer = _pending
    pending: list[tuple[Path, Path]] = []
    _pending = pending
    try:
        yield
    except BaseException:
        for tmp, _ in pending:
            _remove(tmp)
        raise
    finally:
        _pending = outer
    if outer is not None:
        outer.extend(pending)
        return
    for j, (tmp, target) in enumerate(pending):
        try:
            _rename(tmp, target)
        except OSError:
            for later, _ in pending[j + 1 :]:
                _remove(later)
            raise


def write_atomic(path: str | Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` and move the finished file onto ``path``."""
    with atomic_path(path) as tmp:
        write(tmp)


def write_text_atomic(path: str | Path, text: str) -> None:
    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    write_atomic(path, write)


@contextlib.contextmanager
def on_interrupt(hook: Callable[[], None]) -> Iterator[None]:
    """Inside the block, a signal that ends the process (:func:`removed_on_signal`)
    calls ``hook()`` first, from the signal's thread (its errors ignored): for what other
    processes are writing for this one, which this process's own list does not hold."""
    _hooks.append(hook)
    try:
        yield
    finally:
        _hooks.remove(hook)


def remove_temporaries(exit_code: int | None = None) -> None:
    """Remove every temporary file not yet renamed (safe from any thread); then exit
    the process with ``exit_code`` when given, still holding the lock so that no new
    temporary can appear in between. Exiting, the hooks of :func:`on_interrupt` run
    first, innermost first."""
    if exit_code is not None:
        for hook in reversed(list(_hooks)):
            with contextlib.suppress(Exception):
                hook()
    with _lock:
        for box in list(_live):
            _wipe(box)
            _live.discard(box)
        if exit_code is not None:
            os.write(2, b"slipslide: interrupted\n")
            os._exit(exit_code)


_SIGNALS = {signal.SIGINT: 130, signal.SIGTERM: 143}


@contextlib.contextmanager
def removed_on_signal() -> Iterator[None]:
    """On SIGINT/SIGTERM inside the block: remove the temporaries, exit 130/143 at once.

    The signals are blocked in this (the main) thread and in every thread it starts
    (pyarrow's, numba's, the executor's), and a watcher thread waits for them with
    ``sigtimedwait``: a Python signal handler would run only when the main thread next
    runs Python code, which a long pyarrow read or compiled loop delays by seconds. Where
    ``sigtimedwait`` does not exist (macOS), Python handlers do the same, later. Does
    nothing off the main thread.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if not hasattr(signal, "sigtimedwait"):  # pragma: no cover - not on Linux
        handlers = {
            s: signal.signal(s, lambda n, _: remove_temporaries(exit_code=128 + n))
            for s in _SIGNALS
        }
        try:
            yield
        finally:
            for s, h in handlers.items():
                signal.signal(s, h)
        return
    wanted = set(_SIGNALS)
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, wanted)
    stop = threading.Event()

    def watch() -> None:
        while not stop.is_set():
            info = signal.sigtimedwait(wanted, 0.2)
            if info is None:
                continue
            if stop.is_set():  # the block has ended: deliver it as if we were not here
                os.kill(os.getpid(), info.si_signo)
                return
            remove_temporaries(exit_code=_SIGNALS[signal.Signals(info.si_signo)])

    watcher = threading.Thread(target=watch, name="slipslide-signals", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        stop.set()
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
