"""The ``slipslide`` command line: compensate, simulate, demo, evaluate, reproduce, batch.

Every bad input ends with one line on stderr, ``slipslide: error: FILE, row N, field F:
what is wrong``, and exit code 2; never a traceback. Outputs are written to a temporary
file and renamed, so a failed run leaves an existing output untouched. Heavy modules
(numba, pyarrow, matplotlib) are imported only by the command that needs them, so
``slipslide --help`` answers at once.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

EXIT_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"slipslide: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="slipslide",
        description="Train odometry from axle generators: speed, acceleration and wheel "
        "slip/slide-compensated distance, fused over every axle and an accelerometer "
        "(default), or per axle as in Saab, Nasr, Badr 2002 (--method paper).",
    )
    p.add_argument("--version", action="version", version="slipslide 0.1.0")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    c = sub.add_parser("compensate", help="compensate a logger file, write speed and distance")
    c.add_argument(
        "log", help="log file: CSV (also .csv.gz), Parquet (.parquet) or MDF4 (.mf4, .mdf)"
    )
    c.add_argument("--axles", required=True, help="axles TOML file")
    c.add_argument(
        "-o", "--output", required=True, help="output by its suffix: .csv, .csv.gz or .parquet"
    )
    c.add_argument("--events", help="also write the intervals, one row each (CSV/Parquet)")
    c.add_argument("--settings", help="settings TOML (overrides the axles file's [settings])")
    from slipslide.settings import PRESETS, Settings  # no numba: --help stays fast

    c.add_argument(
        "--preset",
        choices=list(PRESETS),
        help="with --method paper: starting settings that the files' keys override: paper "
        "(the paper's readings) or recommended (search-back onset + Hermite)",
    )
    c.add_argument(
        "--method",
        choices=["fusion", *Settings.choices("method")],
        help="fusion (default: one train odometry from every axle and the accelerometer), "
        "the paper's per-axle method, the truncation baseline, or the observer alone",
    )
    c.add_argument("--json", action="store_true", help="print the summary as JSON")
    c.add_argument(
        "--plot",
        help="write figures (PNG; PDF or SVG for a .pdf or .svg PLOT), PLOT with a name "
        "inserted: the fusion's train and axles (PLOT-train.png); --method paper/truncation: "
        "one per axle (PLOT-<axle>.png)",
    )
    c.add_argument(
        "--chunk-rows",
        type=int,
        metavar="N",
        help="read and compensate the log N rows at a time (bounded memory; done by itself "
        "with 262144 rows for logs too big for the whole-log path; 0: the whole log in memory)",
    )

    s = sub.add_parser("simulate", help="simulate a scenario: log, axles, truth and events")
    s.add_argument(
        "scenario",
        nargs="?",
        help="built-in name (slipslide simulate --list) or a scenario TOML file",
    )
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("-o", "--output", help="folder to write into (required)")
    s.add_argument("--plot", action="store_true", help="also write run.png")
    s.add_argument("--list", action="store_true", help="list the built-in scenarios and exit")

    d = sub.add_parser("demo", help="the paper-like HTL run: simulate, compensate, Table I")
    d.add_argument("-o", "--output", default="slipslide-demo", help="folder (default: %(default)s)")
    d.add_argument("--seed", type=int, default=1)

    e = sub.add_parser(
        "evaluate",
        help="score the fused train distance and every method against a truth",
        description="Score the fused train distance (the default method) and every axle "
        "under every method against a truth: a folder from 'slipslide simulate', or --log, "
        "--axles and --truth FILE with just time_s and distance_m (speed_mps and "
        "<axle>_wheel_speed_mps optional), on any times that overlap the log's.",
    )
    e.add_argument("folder", nargs="?", help="a folder written by 'slipslide simulate'")
    e.add_argument("--log", help="the log (default: FOLDER/log.csv)")
    e.add_argument("--axles", help="its axles TOML (default: FOLDER/axles.toml)")
    e.add_argument(
        "--truth", help="CSV/Parquet with time_s, distance_m (default: FOLDER/truth.csv)"
    )
    e.add_argument(
        "--events-truth",
        dest="events_truth",
        help="true intervals: axle, start_s, end_s (default: FOLDER/events.csv if there)",
    )
    e.add_argument("--json", action="store_true", help="print the scores as strict JSON")

    r = sub.add_parser("reproduce", help="reproduce the paper's Table I/II and figures")
    r.add_argument(
        "-o", "--output", default="slipslide-reproduce", help="folder (default: %(default)s)"
    )
    r.add_argument("--seed", type=int, default=1)

    b = sub.add_parser("batch", help="compensate a fleet's logs, on Dask or in process")
    b.add_argument("inputs", nargs="+", help="log files, folders or glob patterns")
    b.add_argument("-o", "--output", required=True, help="folder for outputs and summary")
    b.add_argument("--axles", help="axles TOML for every log (default: axles.toml beside it)")
    b.add_argument("--settings", help="settings TOML (overrides the axles files' [settings])")
    b.add_argument("--preset", help=f"as for compensate: {', '.join(PRESETS)}")
    b.add_argument(
        "--method",
        help=f"as for compensate: {', '.join(['fusion', *Settings.choices('method')])} "
        "(default: the files' or compensate's)",
    )
    b.add_argument(
        "--format",
        choices=["parquet", "csv"],
        default="parquet",
        help="of each log's output (default: %(default)s); the summary is written as both",
    )
    b.add_argument(
        "--chunk-rows",
        type=int,
        help="rows per chunk for every log, as for compensate (0: each log whole; default: "
        "by chunks where a log would not fit in memory)",
    )
    b.add_argument("--workers", type=int, help="1: in process; default: one process per core")
    b.add_argument("--scheduler", help="an existing Dask scheduler, e.g. tcp://host:8786")
    b.add_argument("--report", action="store_true", help="also write report.html")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return 0
    from slipslide.errors import InputError
    from slipslide.io.atomic import removed_on_signal

    try:
        handler = globals()[f"_cmd_{args.command}"]
        _note_cold_engine(args.command)
        with removed_on_signal():  # SIGINT/SIGTERM: temporaries removed, exit 130/143
            return int(handler(args))
    except InputError as exc:
        print(f"slipslide: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("slipslide: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (``slipslide evaluate ... | head``): not an error
        # of the run; stdout is pointed at devnull so that Python's flush at exit is quiet
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:
        name = getattr(exc, "filename", None)
        where = f"{name}: " if name else ""
        print(f"slipslide: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_INPUT


#: The commands that run the compiled engine.
ENGINE_COMMANDS = ("compensate", "demo", "evaluate", "reproduce", "batch")


def _note_cold_engine(command: str) -> None:
    """On a terminal, say that the run is about to compile the engine's kernels (the
    first run after installing or upgrading: half a minute to a minute, silent otherwise)."""
    from slipslide.progress import on_terminal

    if command not in ENGINE_COMMANDS or not on_terminal():
        return
    from slipslide.engine import _cache

    if _cache.cold():
        print(
            "slipslide: compiling the engine's kernels, once after installing (half a "
            "minute to a minute on 2 cores); later runs start in about a second",
            file=sys.stderr,
        )


def warn(message: str) -> None:
    print(f"slipslide: warning: {message}", file=sys.stderr)


def _check_outputs(
    inputs: list[str | None], outputs: list[str | None], *, tables: bool = True
) -> None:
    from slipslide.errors import InputError
    from slipslide.io.formats import output_format

    resolved = {Path(p).resolve() for p in inputs if p is not None}
    seen: set[Path] = set()
    for out in outputs:
        if out is None:
            continue
        if Path(out).resolve() in resolved:
            raise InputError("refusing to overwrite an input file", file=out)
        if Path(out).resolve() in seen:
            raise InputError("named for two outputs of one run", file=out)
        seen.add(Path(out).resolve())
        if Path(out).is_dir():
            raise InputError("is a folder, not an output file name", file=out)
        if tables:
            output_format(out)  # an unknown ending is refused before any work
        parent = Path(out).resolve().parent
        if not parent.is_dir():
            raise InputError(f"folder {parent} does not exist", file=out)
        if not os.access(parent, os.W_OK | os.X_OK):
            raise InputError(f"cannot write into folder {parent}: permission denied", file=out)


def _warn_all(lines: Any) -> None:
    for line in lines:
        warn(line)


def _cmd_compensate(args: argparse.Namespace) -> int:
    from slipslide.io.atomic import all_or_nothing
    from slipslide.io.tables import write_table
    from slipslide.pipeline import compensate_log

    _check_outputs([args.log, args.axles, args.settings], [args.output, args.events])
    _check_outputs([args.log, args.axles, args.settings], [args.plot], tables=False)
    if args.plot:
        from slipslide.plotting import figure_format

        figure_format(args.plot)  # an unknown ending is refused before any work
    if _compensate_in_chunks(args):
        return 0
    result = compensate_log(
        args.log,
        args.axles,
        settings_file=args.settings,
        method=args.method,
        preset=args.preset,
    )
    _warn_all(result.warnings)
    with all_or_nothing():  # replace none of the outputs unless all are written
        write_table(args.output, result.columns())
        if args.events:
            write_table(args.events, result.event_columns())
        if args.plot:
            from slipslide import plotting

            figures = []
            if result.train is not None:  # the fusion: the train and every axle in one
                figures.append(_insert_name(args.plot, "train"))
                speeds = {n: r.speed_raw_mps for n, r in result.axles.items()}
                fig = plotting.plot_train(result.time_s, result.train, speeds, title="train")
                plotting.save(fig, figures[-1])
            else:
                for name, r in result.axles.items():
                    figures.append(_insert_name(args.plot, name))
                    plotting.save(plotting.plot_axle(r, title=name), figures[-1])
    _print_summary(args, result.summary(), result.train_summary(), result.warnings)
    if args.plot and not args.json:
        print("wrote " + ", ".join(str(f) for f in figures))
    return 0


def _compensate_in_chunks(args: argparse.Namespace) -> bool:
    """Run ``compensate`` by chunks (:func:`slipslide.chunked.compensate_if_big`) when
    asked (``--chunk-rows``, ``SLIPSLIDE_CHUNK_ROWS``) or when the log is too big for the
    whole-log path; False when the whole-log path is to run."""
    from slipslide import chunked

    said: list[str] = []

    def warn_and_keep(line: str) -> None:
        said.append(line)
        warn(line)

    run = chunked.compensate_if_big(
        args.log, args.axles, args.output, events=args.events, settings_file=args.settings,
        method=args.method, preset=args.preset, chunk_rows=args.chunk_rows,
        whole_log_reason="--plot needs the whole log's arrays" if args.plot else None,
        warn=warn_and_keep,
    )  # fmt: skip
    if run is None:
        return False
    _warn_all(run.warnings)
    _print_summary(args, run.axles, run.train, (*said, *run.warnings))
    return True


def _print_summary(
    args: argparse.Namespace,
    summary: dict[str, Any],
    train: dict[str, Any] | None,
    warnings: Sequence[str] = (),
) -> None:
    if args.json:  # the warnings too (stderr has them; a script reading stdout needs them)
        doc: dict[str, Any] = {"log": args.log, "output": args.output, "axles": summary}
        if train is not None:
            doc["train"] = train
        doc["warnings"] = list(warnings)
        print(_strict_json(doc))
    else:
        print(_summary_table(summary))
        if train is not None:
            lo, hi = train["train_distance_lo_m"], train["train_distance_hi_m"]
            print(f"train: {train['train_distance_m']:.2f} m (bounds {lo:.2f} .. {hi:.2f} m)")
        print(f"wrote {args.output}" + (f" and {args.events}" if args.events else ""))


def _insert_name(pattern: str, name: str) -> str:
    p = Path(pattern)
    return str(p.with_name(f"{p.stem}-{name}{p.suffix or '.png'}"))


def _summary_table(summary: dict[str, dict[str, Any]]) -> str:
    fused = any("used_share" in s for s in summary.values())
    last = f"{'used %':>8} {'scale':>8}" if fused else f"{'accepted':>8}"
    head = f"{'axle':<10} {'raw m':>10} {'comp. m':>10} {'corr. m':>8} {'intervals':>9} {last}"
    lines = [head, "-" * len(head)]
    for name, s in summary.items():
        if fused:
            tail = f"{100 * s['used_share']:>8.1f} {s['scale']:>8.5f}"
            if s.get("dead"):
                tail += "  dead"
            if s.get("faulty"):
                tail += "  faulty"
        else:
            tail = f"{s['accepted']:>8d}"
        lines.append(
            f"{name:<10} {s['distance_raw_m']:>10.2f} {s['distance_m']:>10.2f} "
            f"{s['correction_m']:>8.2f} {s['intervals']:>9d} {tail}"
        )
    return "\n".join(lines)


def _progress(label: str) -> Any:
    from slipslide.progress import Progress

    return Progress(label)


def _cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from slipslide.errors import InputError
    from slipslide.sim import builtin_scenarios, load_scenario, simulate, write_run

    if args.list:
        print("\n".join(builtin_scenarios()))
        return 0
    for name in ("scenario", "output"):
        if getattr(args, name) is None:
            raise InputError("is required (or --list the built-in scenarios)", field=name)
    scenario = load_scenario(args.scenario)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", file=str(out))
    with _progress(f"simulate {scenario.name}") as bar:
        run = simulate(
            scenario, np.random.default_rng(args.seed), progress=bar.update, seed=args.seed
        )
    paths = write_run(run, out)
    if args.plot:
        from slipslide import plotting

        plotting.save(plotting.plot_simulation(run), out / "run.png")
        paths.append(out / "run.png")
    print(
        f"scenario {scenario.name}, seed {args.seed}: {run.time_s[-1]:.1f} s, "
        f"{run.distance_m[-1]:.1f} m, {len(run.events)} true slip/slide/stiction intervals"
    )
    for p in paths:
        print(f"wrote {p}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from slipslide.evaluation.demo import run_demo
    from slipslide.evaluation.paper import format_table1
    from slipslide.progress import Progress

    demo = run_demo(Path(args.output), seed=args.seed, progress=Progress, stage=print)
    _warn_all(dict.fromkeys(demo.warnings))
    train = demo.fused.train
    print(
        f"\n  fused train odometry (the default): distance {train.distance_m[-1]:.2f} m "
        f"(bounds {train.distance_lo_m[-1]:.2f} .. {train.distance_hi_m[-1]:.2f} m), true "
        f"{demo.true_distance_m:.2f} m;\n  max |error| over the run {demo.fused_max_error_m:.3f} m,"
        " raw axles " + ", ".join(f"{n} {e:.2f} m" for n, e in demo.raw_max_error_m.items())
    )
    print("\n  the paper's per-axle method (--method paper), Table I:")
    for label, reading in demo.readings.items():
        print(f"\n  {label}")
        print(format_table1(demo.tables[label]))
        for name, r in reading.axles.items():
            accepted = sum(e.accepted for e in r.events)
            print(
                f"  {name}: true {demo.true_distance_m:.2f} m, raw {r.distance_raw_m[-1]:.2f} m, "
                f"compensated {r.distance_m[-1]:.2f} m, {accepted}/{len(r.events)} intervals "
                "accepted"
            )
    print(
        "\n  With the paper's k1 (the sample before the deviation crossed its threshold) the "
        "wheel is\n  already off its nominal speed at k1; the endpoint guard sees it and "
        'refuses (README, "Method notes and limits").'
    )
    for f in demo.files:
        if f.suffix == ".png":
            print(f"wrote {f}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from slipslide.errors import InputError
    from slipslide.evaluation.evaluate import evaluate_files, format_evaluation

    if args.folder:
        folder = Path(args.folder)
        if not folder.is_dir():
            raise InputError(
                "no such folder (give a folder from 'slipslide simulate')", file=str(folder)
            )
        log_path = args.log or str(folder / "log.csv")
        axles_path = args.axles or str(folder / "axles.toml")
        truth_path = args.truth or str(folder / "truth.csv")
        events_path = args.events_truth
        if events_path is None and (folder / "events.csv").exists():
            events_path = str(folder / "events.csv")
    else:
        if not (args.log and args.axles and args.truth):
            raise InputError("give a folder, or --log, --axles and --truth")
        log_path, axles_path, truth_path = args.log, args.axles, args.truth
        events_path = args.events_truth
    evaluation = evaluate_files(log_path, axles_path, truth_path, events_path)
    _warn_all(evaluation.warnings)
    if args.json:
        print(_strict_json(evaluation.as_dict()))
    else:
        print(format_evaluation(evaluation))
    return 0


def _strict_json(doc: Any) -> str:
    """``doc`` as strict JSON: nan and infinity are null (strict parsers refuse ``NaN``)."""
    from slipslide.evaluation.evaluate import json_safe

    return json.dumps(json_safe(doc), indent=2, allow_nan=False)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from slipslide.evaluation.paper import format_table1
    from slipslide.evaluation.reproduce import reproduce
    from slipslide.progress import Progress

    folder = Path(args.output)
    done = reproduce(folder, seed=args.seed, progress=Progress)
    print(
        f"wrote {folder}/table1.csv, table1_variants.csv, table2.csv, {done.figures} figures, "
        "report.md, report.html"
    )
    print(format_table1(done.table1))
    return 0


def _cmd_batch(args: argparse.Namespace) -> int:
    """Logic in slipslide.fleet; here the bar (a terminal) or a line per log, exit codes."""
    from slipslide import fleet
    from slipslide.progress import Progress

    bar = Progress("batch", delay_s=0.0)
    state = {"logs": 0, "bytes": 0, "total": 0, "total_bytes": 0}

    def start(jobs: list[Any], where: str) -> None:
        state["total"], state["total_bytes"] = len(jobs), sum(j.size_bytes for j in jobs)
        if bar.enabled:
            bar.update(0, len(jobs), f"0/{len(jobs)} {fleet.logs_word(len(jobs))} on {where}")
        else:
            print(f"{len(jobs)} {fleet.logs_word(len(jobs))} on {where}", flush=True)

    def done(row: dict[str, Any]) -> None:
        state["logs"] += 1
        state["bytes"] += row["bytes"]
        n, total = state["logs"], state["total"]
        failed = None
        if row["status"] != "ok":  # the log's name, then the error without its path
            error, path = row["error"], row.get("input", "")
            reason = error[len(path) :].lstrip(",: ") if path and error.startswith(path) else error
            failed = f"[{n}/{total}] FAILED {row['log']}: {reason}"
        if bar.enabled:
            if failed:
                bar.note(failed)  # (said again at the end, with the others)
            mb = f"{state['bytes'] / 1e6:.1f}/{state['total_bytes'] / 1e6:.1f} MB"
            bar.update(n, total, f"{n}/{total} {fleet.logs_word(total)}, {mb}")
        elif failed:
            print(failed, flush=True)
        else:
            print(f"[{n}/{total}] ok {row['log']} ({row['elapsed_s']:.2f} s)", flush=True)

    with bar:
        result = fleet.batch(
            args.inputs,
            args.output,
            axles=args.axles,
            options=fleet.CompensateOptions(
                settings_file=args.settings,
                method=args.method,
                preset=args.preset,
                chunk_rows=args.chunk_rows,
            ),
            fmt=args.format,
            workers=args.workers,
            scheduler=args.scheduler,
            report=args.report,
            on_start=start,
            on_done=done,
        )
    for row in result.rows:
        for line in row.get("_warnings", []):
            warn(line)
    for row in result.failed:
        print(f"slipslide: error: {row['error']}", file=sys.stderr)
    if result.leftovers:
        warn(
            f"removed {result.leftovers} hidden temporaries an interrupted batch had left "
            f"beside the outputs in {args.output}"
        )
    print(
        f"{len(result.rows)} {fleet.logs_word(len(result.rows))}: "
        f"{len(result.rows) - len(result.failed)} ok, "
        f"{len(result.failed)} failed, {result.elapsed_s:.1f} s on {result.workers}"
    )
    print("wrote " + " and ".join(str(p) for p in result.outputs))
    return 0 if result.ok else 1
