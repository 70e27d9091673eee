"""``slipslide reproduce``: the paper's Table I/II and Figs. 2-8 on the simulated HTL run.

Writes ``table1.csv`` (default settings, the paper's values beside ours),
``table1_variants.csv`` (the same for each variant), ``table2.csv`` (window sizes
2-9 s, 200..900 samples at 100 Hz), the figures and ``report.md`` / ``report.html``,
each atomically.
:func:`reproduce` returns what it wrote; the command line prints it.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slipslide.evaluation.evaluate import method_settings
from slipslide.evaluation.paper import PAIRS, PAPER_TABLE1, table1
from slipslide.evaluation.progress import ProgressFactory, silent

#: The variants of the method registry (:func:`method_settings`) beside the default.
VARIANTS = ("search-back", "search-back+hermite", "last-excursion", "edges")
#: Table II's windows, s: 200-900 samples at the paper's 100 Hz.
WINDOWS = tuple(float(n) for n in range(2, 10))


def _compensate(run: Any, settings: Any) -> dict[str, Any]:
    from slipslide.pipeline import compensate_axle

    return {
        name: compensate_axle(run.counters[name], axle, run.scenario.sample_rate_hz, settings)
        for name, axle in run.axles().items()
    }


@dataclass(frozen=True, kw_only=True)
class ReproduceResult:
    """What :func:`reproduce` wrote.

    Attributes
    ----------
    table1 : dict
        Table I with the default settings, per pair: uncompensated, one and both
        compensated max differences, m.
    files : list of Path
        Tables, figures and the reports, in the order written.
    figures : int
        How many figures.
    """

    table1: dict[str, tuple[float, float, float]]
    files: list[Path]
    figures: int


def reproduce(
    folder: Path, *, seed: int = 1, progress: ProgressFactory = silent
) -> ReproduceResult:
    """Simulate ``htl`` and write Table I/II, Figs. 2-8 and the report into ``folder``."""
    from slipslide import Settings, plotting
    from slipslide.io.atomic import write_text_atomic
    from slipslide.io.tables import write_table
    from slipslide.sim import load_scenario, simulate

    folder.mkdir(parents=True, exist_ok=True)
    with progress("simulate htl") as bar:
        run = simulate(load_scenario("htl"), np.random.default_rng(seed), progress=bar.update)
    registry = method_settings(Settings())
    variants = {"paper (default)": registry["paper"]}
    variants.update({name: registry[name] for name in VARIANTS})
    results = {}
    with progress("compensate variants") as bar:
        for j, (name, s) in enumerate(variants.items()):
            results[name] = _compensate(run, s)
            bar.update(j + 1, len(variants))
    default = results["paper (default)"]
    t1 = table1(default, PAIRS)
    write_table(
        folder / "table1.csv",
        {
            "pair": list(t1),
            "uncompensated_m": [v[0] for v in t1.values()],
            "one_compensated_m": [v[1] for v in t1.values()],
            "both_compensated_m": [v[2] for v in t1.values()],
            "paper_uncompensated_m": [PAPER_TABLE1[p][0] for p in t1],
            "paper_one_compensated_m": [PAPER_TABLE1[p][1] for p in t1],
            "paper_both_compensated_m": [PAPER_TABLE1[p][2] for p in t1],
        },
    )
    rows_v: dict[str, list[Any]] = {
        k: []
        for k in ("method", "pair", "uncompensated_m", "one_compensated_m", "both_compensated_m")
    }
    for name, res in results.items():
        for pair, (u, one, both) in table1(res, PAIRS).items():
            for key, val in zip(rows_v, (name, pair, u, one, both), strict=True):
                rows_v[key].append(val)
    write_table(folder / "table1_variants.csv", rows_v)
    rows2: dict[str, list[Any]] = {
        k: []
        for k in (
            "window_s",
            "method",
            "pair",
            "uncompensated_m",
            "one_compensated_m",
            "both_compensated_m",
        )
    }
    with progress("table II windows") as bar:
        for j, n in enumerate(WINDOWS):
            for name in ("paper (default)", "search-back+hermite"):
                res = _compensate(run, variants[name].replace(window_s=n))
                for pair, (u, one, both) in table1(res, PAIRS).items():
                    for key, val in zip(rows2, (n, name, pair, u, one, both), strict=True):
                        rows2[key].append(val)
            bar.update(j + 1, len(WINDOWS))
    write_table(folder / "table2.csv", rows2)

    best = results["search-back+hermite"]
    t = run.time_s
    figs: list[tuple[str, str]] = []

    def save(fig: Any, name: str, caption: str) -> None:
        plotting.save(fig, folder / name)
        figs.append((name, caption))

    d3 = default["tach3"]
    save(
        plotting.plot_dynamics(
            t,
            d3.distance_raw_m,
            d3.speed_raw_mps,
            d3.accel_mps2,
            title="Fig. 2: longitudinal dynamics (tachometer 3)",
        ),
        "fig2_dynamics.png",
        "Fig. 2: processed distance, speed and acceleration, tachometer 3.",
    )
    r1 = best["tach1"]
    sample = next((j for j, e in enumerate(r1.events) if e.accepted), 0)
    if r1.events:
        save(
            plotting.plot_slip_sample(
                r1,
                sample,
                bound_mps2=variants["paper (default)"].quiet_band_mps2,
                title="Fig. 3: a slip/slide sample (tachometer 1)",
            ),
            "fig3_sample.png",
            "Fig. 3: processed vs interpolated speed and the acceleration "
            "with the +/- bound, one interval of tachometer 1 (search-back+hermite).",
        )
    truth = {"time_s": t, "speed_mps": run.speed_mps}
    for k, name in enumerate(("tach1", "tach2", "tach3"), start=4):
        save(
            plotting.plot_axle(
                best[name],
                truth=truth,
                title=f"Fig. {k}: uncompensated and compensated speed, {name}",
            ),
            f"fig{k}_{name}.png",
            f"Fig. {k}: {name}, raw vs compensated (search-back+hermite); "
            "green accepted, orange refused.",
        )
    for k, name in ((7, "tach1"), (8, "tach2")):
        curves = {
            "uncompensated": default[name].distance_raw_m - default["tach3"].distance_raw_m,
            "paper default, both compensated": default[name].distance_m
            - default["tach3"].distance_m,
            "search-back+hermite, both compensated": best[name].distance_m
            - best["tach3"].distance_m,
        }
        save(
            plotting.plot_differences(t, curves, title=f"Fig. {k}: {name} - tach3"),
            f"fig{k}_{name}_tach3.png",
            f"Fig. {k}: distance difference {name} - tachometer 3.",
        )

    md = _report(t1, rows_v, rows2, figs, seed)
    write_text_atomic(folder / "report.md", md)
    write_text_atomic(folder / "report.html", _html(md, figs))
    files = [folder / n for n in ("table1.csv", "table1_variants.csv", "table2.csv")]
    files += [folder / name for name, _ in figs]
    files += [folder / "report.md", folder / "report.html"]
    return ReproduceResult(table1=t1, files=files, figures=len(figs))


def _report(t1: dict, rows_v: dict, rows2: dict, figs: list[tuple[str, str]], seed: int) -> str:
    lines = [
        "# slipslide: the paper's experiment, reproduced in simulation",
        "",
        f"Simulated HTL run (scenario `htl`, seed {seed}); Saab, Nasr, Badr (2002) Table I "
        "beside ours. Max |distance difference| between tachometers, m.",
        "",
        "## Table I (default settings: the paper's reading)",
        "",
        "| pair | uncompensated | one compensated | both compensated | paper |",
        "|---|---:|---:|---:|---|",
    ]
    for pair, (u, one, both) in t1.items():
        p = PAPER_TABLE1[pair]
        lines.append(
            f"| {pair} | {u:.2f} | {one:.2f} | {both:.2f} | {p[0]:.2f} / {p[1]:.2f} / {p[2]:.2f} |"
        )
    lines += [
        "",
        "## Table I for each variant",
        "",
        "| method | pair | uncompensated | one compensated | both compensated |",
        "|---|---|---:|---:|---:|",
    ]
    for j in range(len(rows_v["method"])):
        lines.append(
            f"| {rows_v['method'][j]} | {rows_v['pair'][j]} | "
            f"{rows_v['uncompensated_m'][j]:.2f} | {rows_v['one_compensated_m'][j]:.2f} | "
            f"{rows_v['both_compensated_m'][j]:.2f} |"
        )
    lines += [
        "",
        "## Table II: window size",
        "",
        "The paper reports compatible results for N = 300-700 samples (3-7 s) and worse outside; "
        "its figures were lost in extraction.",
        "",
        "| window s | method | pair | uncompensated | one compensated | both compensated |",
        "|---:|---|---|---:|---:|---:|",
    ]
    for j in range(len(rows2["method"])):
        lines.append(
            f"| {rows2['window_s'][j]:g} | {rows2['method'][j]} | {rows2['pair'][j]} | "
            f"{rows2['uncompensated_m'][j]:.2f} | {rows2['one_compensated_m'][j]:.2f} | "
            f"{rows2['both_compensated_m'][j]:.2f} |"
        )
    lines += [
        "",
        "## Where the paper's method falls short",
        "",
        "- With the paper's start index (the sample before the deviation crossed its "
        "threshold) the wheel is already 0.1-0.4 m/s off its nominal speed; the endpoint "
        "guard refuses such intervals, so the default removes little and harms nothing.",
        "- Several slips while starting from rest merge into one long interval over which "
        "the train's own acceleration changes; a straight line misplaces the distance there "
        "(the chord and duration guards refuse; the Hermite variant follows the end "
        "accelerations).",
        "- Slides while braking: the searched-back onset lands where the brake application "
        "begins, so the Hermite curve starts from the coasting acceleration while the train "
        "already decelerates; the endpoint guard refuses it and the slide's under-reading "
        "stays (README, Accuracy). Slides while braking to a stop end in the stop itself. "
        "An unpowered axle as `reference_axle` rebuilds such intervals when it is quiet "
        "over them (beyond the paper).",
        "- Slow slips below the vehicle's own acceleration are invisible (scenario "
        "`low-accel-slip`, benchmarks/accuracy.py).",
        "",
        "## Figures",
        "",
    ]
    for name, caption in figs:
        lines += [f"![{caption}]({name})", "", caption, ""]
    return "\n".join(lines)


def _html(md: str, figs: list[tuple[str, str]]) -> str:
    body = []
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if set("".join(cells)) <= set("-:"):
                continue
            if not in_table:
                body.append("<table>")
                in_table = True
            body.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("!["):
            src = line[line.index("(") + 1 : -1]
            body.append(f'<p><img src="{html.escape(src)}" style="max-width:100%"></p>')
        elif line.startswith("- "):
            body.append(f"<li>{html.escape(line[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{html.escape(line)}</p>")
    if in_table:
        body.append("</table>")
    style = (
        "body{font-family:sans-serif;max-width:60em;margin:auto}"
        "td{border:1px solid #ccc;padding:2px 6px}"
    )
    head = f"<meta charset='utf-8'><title>slipslide report</title><style>{style}</style>"
    return f"<!doctype html><html><head>{head}</head><body>{''.join(body)}</body></html>\n"
