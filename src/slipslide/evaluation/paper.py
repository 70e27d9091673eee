"""The paper's reference figures and the Table I metric (ALGORITHM.md section 6).

Saab, Nasr, Badr (2002), Table I: the max absolute distance difference between two
tachometers, uncompensated, with one of them compensated and with both.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: Saab, Nasr, Badr (2002), Table I: max |difference| of distance, m.
PAPER_TABLE1 = {
    "1-3": (14.65, 2.64, 2.04),
    "2-3": (15.58, 2.58, 1.74),
}

#: The tachometer pairs of Table I (the third tachometer is unpowered).
PAIRS = (("tach1", "tach3"), ("tach2", "tach3"))


def table1(
    results: Mapping[str, Any], pairs: tuple[tuple[str, str], ...] = PAIRS
) -> dict[str, tuple[float, float, float]]:
    """Table I: uncompensated, one compensated, both compensated max differences, m."""
    from slipslide.evaluation.metrics import max_abs_difference

    table = {}
    for a, ref in pairs:
        ra, rr = results[a], results[ref]
        table[f"{a[-1]}-{ref[-1]}"] = (
            max_abs_difference(ra.distance_raw_m, rr.distance_raw_m),
            max_abs_difference(ra.distance_m, rr.distance_raw_m),
            max_abs_difference(ra.distance_m, rr.distance_m),
        )
    return table


def format_table1(table: Mapping[str, tuple[float, float, float]]) -> str:
    """Table I as text, the paper's values beside ours."""
    head = (
        f"{'pair':<6}{'uncompensated m':>17}{'one compensated m':>19}{'both compensated m':>20}"
        f"   paper (same columns)"
    )
    lines = [head, "-" * len(head)]
    for pair, (u, one, both) in table.items():
        p = PAPER_TABLE1.get(pair)
        paper = f"{p[0]:.2f} / {p[1]:.2f} / {p[2]:.2f}" if p else ""
        lines.append(f"{pair:<6}{u:>17.2f}{one:>19.2f}{both:>20.2f}   {paper}")
    return "\n".join(lines)
