"""Streaming rule 0: dead sensors (docs/fusion.md, Streaming).

A sensor that gives no pulse while most of the other axles run
:data:`~slipslide.fusion.settings.DEAD_MOVE_M` is dead, or its wheel is locked: the causal
filter takes it as standing until it counts again, so that it is not taken back at a stop
and does not hold the train standing as it starts again. One that never counted is judged
at the log's start, and Step 2 then starts again from the other axles
(:func:`slipslide.engine.fusion.restart_dead`). :class:`DeadWatch` judges row by row as the
streaming unit runs; :func:`dead_rows` judges a whole log's rows with it, with the same bits
(``fuse(..., smooth=False)``). The batch knows each silent run's end, and its passes take
the whole run as dead (docs/fusion.md Step 3 rule 0c: :func:`dead_spans`).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from slipslide.fusion.settings import DEAD_MOVE_M


def judging_second(rate: float, braking_accel: float) -> tuple[int, float]:
    """Streaming rule 0's second, ``m = max(5, round(rate))`` samples, and the change of
    a distance a second over 3 s below which the train brakes, ``-3 braking_accel (m T)^2``."""
    m = max(5, round(rate))
    return m, -3.0 * braking_accel * (m / rate) ** 2


def brakes(
    now: NDArray[np.float64],
    second_before: NDArray[np.float64],
    three_before: NDArray[np.float64],
    four_before: NDArray[np.float64],
    slowing: float,
) -> bool:
    """The train brakes (streaming rule 0, Step 3 rule 0c): the median over the axles
    given of their distance over the last second less their distance over the second
    that ended 3 s before it is below ``slowing`` (:func:`judging_second`)."""
    return bool(np.median((now - second_before) - (three_before - four_before)) < slowing)


@dataclass(frozen=True)
class DeadJudgement:
    """What one judgement row changed.

    Attributes
    ----------
    dead : tuple of int
        The axles judged dead at the row (from the next row on), in axle order.
    alive : tuple of int
        The dead axles that counted again (no longer dead from the next row on).
    ran : dict of int to tuple of (int, int)
        Per axle judged dead: how many of the fusion's other axles not dead ran more than
        ``DEAD_MOVE_M`` meanwhile, and how many there were.
    start : float or None
        Where an axle judged dead never counted: ``M``, the median measured distance of
        the fusion's axles not dead, m, at which Step 2 starts again; else None.
    out : tuple of int
        The dead axles Step 2's parameters leave out from the next row on
        (:attr:`DeadWatch.out`).
    first : tuple of int
        The axles of ``dead`` judged dead for the first time (each is warned of once).
    """

    dead: tuple[int, ...]
    alive: tuple[int, ...]
    ran: Mapping[int, tuple[int, int]]
    start: float | None
    out: tuple[int, ...]
    first: tuple[int, ...]


class DeadWatch:
    """Streaming rule 0's judgements over ``n`` counter axles (docs/fusion.md, Streaming):
    :meth:`judge` after each row that is a multiple of :attr:`m` (``r >= m``), with every
    axle's measured distance there and the fusion's axles (those rule 0b has not left
    out). :attr:`dead` says which axles are dead from the row after."""

    def __init__(self, n: int, rate: float, braking_accel: float) -> None:
        self.m, self.slowing = judging_second(rate, braking_accel)
        self.dead = np.zeros(n, dtype=np.bool_)
        #: the dead axles Step 2's parameters leave out: one that never counted, one that
        #: stopped while the train did not brake, and one still dead as the train moves
        #: again after a stop (a wheel that locks under braking rolls again with it)
        self.out = np.zeros(n, dtype=np.bool_)
        self.never = np.ones(n, dtype=np.bool_)  # c_j = 0 still
        self.at_c = np.zeros((n, n))  # per axle j: every axle's y at its row c_j (y(0) = 0)
        self.braked_c = np.zeros(n, dtype=np.bool_)  # the train braked at c_j
        self.stood = np.zeros(n, dtype=np.bool_)  # dead through a judgement row it stood at
        self.ever = np.zeros(n, dtype=np.bool_)  # judged dead at some row
        # every axle's y at the last four judgement rows (from row 0, where y(0) = 0)
        self.last: list[NDArray[np.float64]] = [np.zeros(n)]

    def _brakes(self, y: NDArray[np.float64], rolling: list[int]) -> bool:
        """The train brakes at this judgement row: the median over the axles ``rolling`` of
        their distance over the last second less their distance over the second that
        ended 3 s before it is below :attr:`slowing`."""
        last = self.last
        if len(last) < 4 or not rolling:
            return False
        return brakes(
            y[rolling], last[-1][rolling], last[-3][rolling], last[-4][rolling], self.slowing
        )

    def judge(self, y: NDArray[np.float64], live: Sequence[int]) -> DeadJudgement | None:
        """The judgement after a judgement row whose measured distances are ``y`` (every
        axle's), over the fusion's axles ``live``; None where nothing changes."""
        at_c = self.at_c
        counted = y != np.diagonal(at_c)
        rolling = [i for i in live if counted[i] and not self.dead[i]]
        brakes = self._brakes(y, rolling)
        self.last = [*self.last[-3:], y.copy()]
        if counted.all() and not self.dead.any():  # (most rows: every axle counted)
            at_c[:] = y
            self.never[:] = False
            self.braked_c[:] = brakes
            return None
        changed = np.flatnonzero(counted).tolist()
        for j in changed:  # c_j = r
            at_c[j] = y
            self.never[j] = False
            self.braked_c[j] = brakes
        alive = tuple(j for j in changed if self.dead[j])
        self.stood[list(alive)] = False
        before = self.dead.copy()  # (the others as they were before this row's judgements)
        self.dead[list(alive)] = False
        newly: list[int] = []
        ran: dict[int, tuple[int, int]] = {}
        moved = set(changed)
        for j in live:
            if before[j] or j in moved:
                continue
            others = [i for i in live if i != j and not before[i]]
            if not others:
                continue
            far = int((np.abs(y[others] - at_c[j, others]) > DEAD_MOVE_M).sum())
            if 2 * far > len(others):
                newly.append(j)
                ran[j] = (far, len(others))
        self.dead[newly] = True
        out = self.out & self.dead
        out[[j for j in newly if self.never[j] or not self.braked_c[j]]] = True
        if any(counted[i] for i in live if not self.dead[i]):  # the train moves
            out |= self.dead & self.stood  # (dead through a stop: not a locked wheel)
        else:  # it stands (dead before this row and still dead after it)
            self.stood |= before & self.dead
        changed_out = not np.array_equal(out, self.out)
        self.out = out
        if not newly and not alive and not changed_out:
            return None
        start = None
        if any(self.never[j] for j in newly):
            start = float(np.median(y[[i for i in live if not self.dead[i]]]))
        first = tuple(j for j in newly if not self.ever[j])
        self.ever[newly] = True
        out_axles = tuple(np.flatnonzero(out).tolist())
        return DeadJudgement(tuple(newly), alive, ran, start, out_axles, first)


def dead_rows(
    y: NDArray[np.float64],
    rate: float,
    braking_accel: float,
    left_out: Collection[tuple[int, int]] = (),
) -> list[tuple[int, DeadJudgement]]:
    """Streaming rule 0's judgements over a log of counter axles (``y`` (n, N) their
    measured distances from the first sample), as the streaming unit's
    :class:`DeadWatch` makes them row by row: ``(r, judgement)`` in order. ``left_out``:
    rule 0b's ``(r, j)``, axle ``j`` out of the fusion after row ``r`` (rule 0 judges
    before rule 0b at a row)."""
    n, N = y.shape
    watch = DeadWatch(n, rate, braking_accel)
    out: dict[int, list[int]] = {}
    for r, j in left_out:
        out.setdefault(r, []).append(j)
    live = list(range(n))
    found: list[tuple[int, DeadJudgement]] = []
    for r in range(watch.m, N, watch.m):
        judged = watch.judge(y[:, r], live)
        if judged is not None:
            found.append((r, judged))
        if r in out:
            live = [i for i in live if i not in out[r]]
    return found


def dead_line(name: str, ran: tuple[int, int], where: str, start: float | None) -> str:
    """The warning of an axle streaming rule 0 judges dead the first time (``ran`` as
    :class:`DeadJudgement` gives it, ``where`` naming the row, ``start`` its ``start``)."""
    far, of = ran
    others = (
        "the other axle"
        if of == 1
        else (f"the other {of} axles" if far == of else f"{far} of the other {of} axles")
    )
    line = (
        f"axle '{name}' has given no pulse while {others} ran more than "
        f"{DEAD_MOVE_M:g} m ({where}): a dead sensor, or a locked wheel? Taken as standing "
        "until it counts again (docs/fusion.md, Streaming rule 0)"
    )
    if start is not None:
        line += (
            f"; it never counted, and the train's estimate starts again from the others, "
            f"at {start:.1f} m"
        )
    return line


def dead_spans(
    read: Callable[[int, int], NDArray[np.float64]],
    size: int,
    counters: Sequence[int],
    chunk_rows: int,
) -> list[tuple[int, int, int]]:
    """Docs/fusion.md Step 3 rule 0c: each counter axle's dead spans, ``(axle, first,
    last)`` (samples, both included), in the order found.

    A span is a maximal run of samples ``[a, b]`` (``a >= 1``) over which the axle's
    measured distance does not change, by whose end more than half of the other counter
    axles have run more than :data:`~slipslide.fusion.settings.DEAD_MOVE_M` since sample
    ``a - 1``. ``read(a, b)`` gives the measured distances over ``[a, b)``, axle by axle,
    ``chunk_rows`` samples at a time (the whole log at once, or a file's chunks).
    """
    spans: list[tuple[int, int, int]] = []
    if len(counters) < 2:
        return spans
    rows = np.array(counters)
    start = np.ones(len(rows), dtype=np.int64)  # each axle's silent run so far: its start
    at: list[NDArray[np.float64]] = []  # ... and the distances at its start - 1
    last: NDArray[np.float64] | None = None  # the distances at the previous chunk's end
    step = 0.0  # the largest change of a distance from one sample to the next so far
    for a in range(0, size, chunk_rows):
        b = min(size, a + chunk_rows)
        chunk = read(a, b)[rows]
        full = chunk if last is None else np.concatenate([last[:, None], chunk], axis=1)
        base = a if last is None else a - 1  # the sample of full's first column
        if not at:
            at = [full[:, 0].copy() for _ in rows]
        # (a run shorter than 10 m at the largest step so far cannot be dead: most are)
        step = max(step, float(np.abs(np.diff(full, axis=1)).max(initial=0.0)))
        for j in range(len(rows)):
            moved = np.flatnonzero(full[j, 1:] != full[j, :-1]) + 1 + base  # it counted
            firsts = np.concatenate([[start[j]], moved[:-1] + 1])  # runs: [firsts, moved - 1]
            stops = moved - 1
            keep = np.flatnonzero((stops >= firsts) & ((stops - firsts + 2) * step > DEAD_MOVE_M))
            if keep.size:
                ref = full[:, np.maximum(moved[keep - 1], base) - base]  # each run's sample a - 1
                if keep[0] == 0:
                    ref[:, 0] = at[j]
                far = np.abs(full[:, stops[keep] - base] - ref) > DEAD_MOVE_M
                others = np.delete(far, j, axis=0)
                dead = 2 * others.sum(axis=0) > others.shape[0]
                for f, t in zip(firsts[keep][dead], stops[keep][dead], strict=True):
                    spans.append((int(rows[j]), int(f), int(t)))
            if moved.size:
                start[j] = moved[-1] + 1
                at[j] = full[:, moved[-1] - base].copy()
        last = full[:, -1].copy()
    assert last is not None or size == 0
    for j in range(len(rows)):  # the runs still silent at the log's end
        if last is not None and start[j] <= size - 1:
            far = np.abs(last - at[j]) > DEAD_MOVE_M
            others = np.delete(far, j)
            if 2 * int(others.sum()) > others.size:
                spans.append((int(rows[j]), int(start[j]), size - 1))
    return spans


def span_outs(
    read: Callable[[int, int], NDArray[np.float64]],
    spans: Sequence[tuple[int, int, int]],
    counters: Sequence[int],
    rate: float,
    braking_accel: float,
    chunk_rows: int,
) -> list[tuple[int, int, int, int]]:
    """Docs/fusion.md Step 3 rule 0c: each dead span ``(axle, first, last)`` with the
    sample from which it is *out* (takes the axle out of ``has_free``; ``last + 1``:
    never).

    A span is out from its first sample, but where the train braked at its last count
    (the sample before it: the median over the other counter axles that counted over
    the second before of their distance over that second less their distance over the
    second that ended 3 s before it is below ``-3 braking_accel (1 s)^2``, as streaming
    rule 0 judges): then from the first sample at which some other counter axle counts
    after a sample at which none of them had counted over the second before it (a wheel
    locked under braking rolls again as the train starts; a dead sensor does not).
    ``read(a, b)``: the measured distances over ``[a, b)``, axle by axle.
    """
    m, slowing = judging_second(rate, braking_accel)
    found: list[tuple[int, int, int, int]] = []
    for i, a, b in spans:
        others = [j for j in counters if j != i]
        r = a - 1
        braked = False
        if r >= 4 * m:
            w = read(r - 4 * m, r + 1)[others]
            rolling = w[:, -1] != w[:, -1 - m]
            if rolling.any():
                w = w[rolling]
                braked = brakes(w[:, -1], w[:, -1 - m], w[:, m], w[:, 0], slowing)
        out = a
        if braked:  # out once the train moves after it stood (none found: never)
            out = b + 1
            stood = False
            for c in range(max(a, m), b + 1, chunk_rows):
                e = min(b + 1, c + chunk_rows)
                w = read(c - m, e)[others]  # samples c - m .. e - 1
                ks = np.arange(c, e)
                if not stood:
                    still = (w[:, m:] == w[:, :-m]).all(axis=0)  # none counted over 1 s
                    if not still.any():
                        continue
                    t = int(np.argmax(still))
                    stood = True
                    ks, w_from = ks[t + 1 :], t + 1
                else:
                    w_from = 0
                moves = (w[:, m + w_from :] != w[:, m + w_from - 1 : -1]).any(axis=0)
                if moves.any():
                    out = int(ks[int(np.argmax(moves))])
                    break
        found.append((i, a, b, out))
    return found


def dead_span_outs(
    read: Callable[[int, int], NDArray[np.float64]],
    size: int,
    counters: Sequence[int],
    rate: float,
    braking_accel: float,
    chunk_rows: int,
) -> list[tuple[int, int, int, int]]:
    """Docs/fusion.md Step 3 rule 0c over a log (in memory or by chunks): its dead spans
    (:func:`dead_spans`) with the samples they are out from (:func:`span_outs`)."""
    spans = dead_spans(read, size, counters, chunk_rows)
    return span_outs(read, spans, counters, rate, braking_accel, chunk_rows)


def span_mask(
    spans: Sequence[tuple[int, int, int, int]], n: int, a: int, b: int
) -> NDArray[np.int8]:
    """Step 3 rule 0c over samples ``[a, b)``: ``(n, b - a)``, bit 0 where an axle is in
    one of ``spans`` (:func:`span_outs`: dead), bit 1 where it is also out; ``(n, 0)``
    where none meets them (the passes then read none)."""
    mask = np.zeros((n, b - a), dtype=np.int8)
    for i, f, t, out in spans:
        if f < b and t >= a:
            mask[i, max(f, a) - a : min(t + 1, b) - a] = 1
        if out <= t and out < b and t >= a:
            mask[i, max(out, a) - a : min(t + 1, b) - a] = 3
    return mask if mask.any() else mask[:, :0]
