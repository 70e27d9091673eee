"""Figures (matplotlib, Agg backend): the only module that imports matplotlib.

Results hand off to these functions (``AxleResult.plot()``); computing stays elsewhere.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from slipslide.result import AxleResult


def _figure(rows: int, height: float = 2.4, width: float = 10.0) -> tuple[Figure, Any]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height * rows), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


#: the figure formats by file ending (matplotlib's own writers, no extra package)
FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}


def figure_format(path: str | Path) -> str:
    """The format a figure is written in, from the file's ending: ``.png`` (or none),
    ``.pdf``, ``.svg``; any other is refused (before a run: ``slipslide compensate``)."""
    from slipslide.errors import InputError

    suffix = Path(path).suffix.lower()
    if suffix == "":
        return "png"
    if suffix not in FORMATS:
        raise InputError(
            f"a figure is written as .png, .pdf or .svg, not {suffix!r}", file=str(path)
        )
    return FORMATS[suffix]


def save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` atomically, as PNG, PDF or SVG by the file's ending."""
    from slipslide.io.atomic import write_atomic

    kind = figure_format(path)
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format=kind))
    return Path(path)


def _shade(axes: Sequence[Any], result: AxleResult) -> None:
    for e in result.events:
        color = "tab:green" if e.accepted else "tab:orange"
        for ax in axes:
            ax.axvspan(e.start_s, e.end_s, color=color, alpha=0.15, lw=0)


def plot_axle(result: AxleResult, *, truth: Any = None, title: str = "") -> Figure:
    """Speed raw/compensated, acceleration with its rolling deviation, distance change.

    ``truth`` may be a mapping with ``time_s`` and ``speed_mps`` to overlay.
    Green spans: accepted intervals; orange: refused.
    """
    t = result.time_s
    fig, ax = _figure(3)
    ax[0].plot(t, result.speed_raw_mps, color="tab:red", lw=0.7, label="observer (raw)")
    ax[0].plot(t, result.speed_mps, color="tab:blue", lw=1.0, label="compensated")
    if truth is not None:
        ax[0].plot(truth["time_s"], truth["speed_mps"], color="k", lw=0.8, ls="--", label="true")
    ax[0].set_ylabel("speed, m/s")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(t, result.accel_mps2, color="tab:gray", lw=0.5, label="acceleration")
    ax[1].plot(t, result.accel_std_mps2, color="tab:purple", lw=1.0, label="rolling std")
    s = result.settings
    ax[1].axhline(
        s.start_threshold_mps2, color="tab:purple", ls="--", lw=0.7, label="start/end threshold"
    )
    ax[1].axhline(s.end_threshold_mps2, color="tab:purple", ls=":", lw=0.7)
    ax[1].set_ylabel("m/s^2")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[2].plot(t, result.distance_m - result.distance_raw_m, color="tab:blue")
    ax[2].set_ylabel("compensated - raw, m")
    ax[2].set_xlabel("time, s")
    _shade(ax, result)
    if title:
        fig.suptitle(title)
    return fig


def plot_train(
    time_s: Any, train: Any, axle_speeds: Mapping[str, Any], *, title: str = ""
) -> Figure:
    """The fused train (:class:`slipslide.fusion.FusionResult` ``train``): its speed over
    each axle's observer speed (``axle_speeds``, m/s), each axle's slip (red) and slide
    (blue) spans; each axle's compensated minus counted distance; the train distance's
    under- and over-reading widths."""
    t = np.asarray(time_s)
    names = list(train.state)
    fig, ax = _figure(3)
    for name in names:
        ax[0].plot(t, axle_speeds[name], lw=0.6, alpha=0.8, label=name)
    ax[0].plot(t, train.speed_mps, color="k", lw=1.2, label="train (fused)")
    ax[0].set_ylabel("speed, m/s")
    ax[0].axvspan(t[0], t[0], color="tab:red", alpha=0.3, lw=0, label="an axle slips")
    ax[0].axvspan(t[0], t[0], color="tab:blue", alpha=0.3, lw=0, label="an axle slides")
    ax[0].legend(loc="upper right", fontsize=8, ncol=min(len(names) + 3, 6))
    for name in names:
        ax[1].plot(t, train.axle_distance_m[name] - train.axle_distance_raw_m[name], lw=0.9,
                   label=name)  # fmt: skip
        state = np.asarray(train.state[name])
        for kind, color in ((1, "tab:red"), (2, "tab:blue")):
            on = np.diff(np.concatenate([[0], (state == kind).astype(np.int8), [0]]))
            for a, b in zip(np.flatnonzero(on == 1), np.flatnonzero(on == -1), strict=True):
                ax[0].axvspan(t[a], t[b - 1], color=color, alpha=0.12, lw=0)
    ax[1].set_ylabel("compensated - counted, m")
    ax[1].legend(loc="best", fontsize=8, ncol=min(len(names), 5))  # off the final steps
    d = np.asarray(train.distance_m)
    ax[2].plot(t, np.asarray(train.distance_hi_m) - d, color="tab:orange", ls="--",
               label="hi - distance")  # fmt: skip
    ax[2].plot(t, d - np.asarray(train.distance_lo_m), color="tab:green", label="distance - lo")
    ax[2].set_ylabel("bound widths, m")
    ax[2].set_xlabel("time, s")
    ax[2].legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def plot_slip_sample(
    result: AxleResult, event_index: int, *, bound_mps2: float, title: str = ""
) -> Figure:
    """The paper's Fig. 3: one interval's speed (raw vs interpolated) and acceleration with
    the +/- bound lines."""
    e = result.events[event_index]
    t = result.time_s
    pad = max(2.0, 0.3 * e.duration_s)
    m = (t >= e.start_s - pad) & (t <= e.end_s + pad)
    fig, ax = _figure(2, height=2.6, width=8)
    ax[0].plot(t[m], result.speed_raw_mps[m], color="tab:red", lw=0.8, label="processed")
    ax[0].plot(t[m], result.speed_mps[m], color="tab:blue", lw=1.2, label="interpolated")
    ax[0].set_ylabel("speed, m/s")
    ax[0].legend(fontsize=8)
    ax[1].plot(t[m], result.accel_mps2[m], color="tab:gray", lw=0.8)
    ax[1].axhline(bound_mps2, color="k", ls=":", lw=0.8)
    ax[1].axhline(-bound_mps2, color="k", ls=":", lw=0.8)
    ax[1].set_ylabel("acceleration, m/s^2")
    ax[1].set_xlabel("time, s")
    for a in ax:
        a.axvline(e.start_s, color="tab:green", lw=0.8)
        a.axvline(e.end_s, color="tab:green", lw=0.8)
    if title:
        fig.suptitle(title)
    return fig


def plot_dynamics(
    time_s: np.ndarray,
    distance: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    *,
    title: str = "",
) -> Figure:
    """The paper's Fig. 2: distance, speed and acceleration of one tachometer."""
    fig, ax = _figure(3, height=2.0, width=8)
    ax[0].plot(time_s, distance)
    ax[0].set_ylabel("distance, m")
    ax[1].plot(time_s, speed)
    ax[1].set_ylabel("speed, m/s")
    ax[2].plot(time_s, accel, lw=0.5)
    ax[2].set_ylabel("accel., m/s^2")
    ax[2].set_xlabel("time, s")
    if title:
        fig.suptitle(title)
    return fig


def plot_differences(
    time_s: np.ndarray, curves: dict[str, np.ndarray], *, title: str = ""
) -> Figure:
    """The paper's Figs. 7-8: distance differences between two tachometers."""
    fig, ax = _figure(1, height=3.2, width=8)
    for label, values in curves.items():
        ax[0].plot(time_s, values, lw=1.0, label=label)
    ax[0].axhline(0.0, color="k", lw=0.5)
    ax[0].set_ylabel("distance difference, m")
    ax[0].set_xlabel("time, s")
    ax[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def plot_simulation(run: Any) -> Figure:
    """One simulated run: train and wheel speeds, creep, and the true events."""
    fig, ax = _figure(3)
    t = run.time_s
    ax[0].plot(t, run.speed_mps, color="k", lw=1.2, label="train")
    for name, u in run.wheel_speed_mps.items():
        ax[0].plot(t, u, lw=0.6, label=name)
    ax[0].set_ylabel("speed, m/s")
    ax[0].legend(fontsize=8, loc="upper right")
    for name, c in run.creep.items():
        ax[1].plot(t, c, lw=0.6, label=name)
    ax[1].set_ylabel("creepage")
    ax[1].legend(fontsize=8, loc="upper right")
    for name in run.wheel_speed_mps:
        ax[2].plot(t, run.wheel_distance_m[name] - run.distance_m, lw=0.8, label=name)
    ax[2].set_ylabel("wheel - train distance, m")
    ax[2].set_xlabel("time, s")
    colors = {"slip": "tab:red", "slide": "tab:blue", "stiction": "tab:orange"}
    for e in run.events:
        for a in ax:
            a.axvspan(e.start_s, e.end_s, color=colors.get(e.kind, "gray"), alpha=0.12, lw=0)
    fig.suptitle(f"scenario {run.scenario.name} (red: slip, blue: slide, orange: stiction)")
    return fig


def plot_fleet_slip_share(
    logs: Sequence[str],
    shares: Mapping[str, Sequence[float | None]],
    *,
    failed: Sequence[bool] = (),
) -> Figure:
    """Slip/slide share per log of a batch (``slipslide batch --report``).

    Parameters
    ----------
    logs : sequence of str
        The logs' names, one bar each.
    shares : dict of str to sequence of float or None
        Per axle, per log, the share of samples inside a slip/slide interval (0..1);
        None where the axle is not in that log or the log failed.
    failed : sequence of bool
        Logs that failed, marked with a red ``x`` on the axis.
    """
    n = len(logs)
    fig, ax = _figure(1, height=3.2, width=min(14.0, max(8.0, 0.25 * n)))
    a = ax[0]
    x = np.arange(n)
    table = np.array(
        [[np.nan if v is None else 100.0 * v for v in values] for values in shares.values()],
        dtype=np.float64,
    ).reshape(len(shares), n)
    worst = np.zeros(n)
    has = np.any(~np.isnan(table), axis=0) if table.size else np.zeros(n, bool)
    if table.size:
        worst[has] = np.nanmax(table[:, has], axis=0)
    a.bar(x, worst, color="tab:gray", alpha=0.35, label="largest axle")
    for name, row in zip(shares, table, strict=True):
        a.plot(x, row, ls="none", marker="o", ms=4, label=name)
    bad = np.flatnonzero(np.asarray(failed, dtype=bool)) if len(failed) else np.zeros(0, int)
    if bad.size:
        a.plot(
            bad, np.zeros(bad.size), ls="none", marker="x", ms=8, color="tab:red", label="failed"
        )
    a.set_ylabel("slip/slide share, % of samples")
    a.set_ylim(0.0, max(1.0, 1.15 * float(worst.max(initial=0.0))))  # shares start at 0
    a.set_xlim(-0.6, n - 0.4)
    if n <= 40:
        a.set_xticks(x, [str(s) for s in logs], rotation=60, ha="right", fontsize=7)
    else:
        a.set_xlabel("log (order of the summary)")
    a.legend(fontsize=8, loc="upper right", ncols=min(6, len(shares) + 2))
    fig.suptitle(f"slip/slide share per log ({n} logs)")
    return fig
