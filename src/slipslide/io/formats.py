"""Which file format a name means, and what a CSV file's first lines say about its dialect.

Input formats (by the name's ending, case-insensitive): ``.parquet``; ``.mf4``/``.mdf``
(ASAM MDF4, read with asammdf, the optional extra ``slipslide[mdf]``); ``.csv.gz``/``.gz``
(gzip'd CSV); anything else is read as CSV text. Output formats: ``.csv``, ``.csv.gz``,
``.parquet``; any other ending is refused before any work is done.

A CSV header is read here, not by pyarrow, so that a UTF-8 byte-order mark, a ``;`` or
tab delimiter, quoted names and spaces around the names all work: the delimiter is the
one of ``,``, ``;``, tab that splits the header and the first data lines into the same
number (> 1) of fields, the most fields winning; with ``;`` or tab, a decimal comma in
the data (``0,01``) is recognised.
"""

from __future__ import annotations

import csv
import gzip
import io
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from slipslide.errors import InputError

#: Output endings and the format each writes.
OUTPUT_FORMATS = {".csv": "csv", ".csv.gz": "csv.gz", ".parquet": "parquet"}

#: Longest CSV cell read by the line-by-line scan (Python's csv module's own limit).
CELL_LIMIT = 128 * 1024

_DELIMITERS = (",", ";", "\t")
_SAMPLE_BYTES = 64 * 1024


def input_format(path: str | Path) -> str:
    """``"parquet"``, ``"mdf"``, ``"csv.gz"`` or ``"csv"`` for a log file name."""
    name = str(path).lower()
    if name.endswith(".parquet"):
        return "parquet"
    if name.endswith((".mf4", ".mdf")):
        return "mdf"
    if name.endswith(".gz"):
        return "csv.gz"
    return "csv"


def output_format(path: str | Path) -> str:
    """The format an output name asks for; :class:`InputError` for an unknown ending."""
    name = str(path).lower()
    for ending in (".csv.gz", ".csv", ".parquet"):
        if name.endswith(ending):
            return OUTPUT_FORMATS[ending]
    suffix = "".join(Path(str(path)).suffixes[-2:]) or "(none)"
    raise InputError(
        f"unknown output format {suffix!s}: the name must end in .csv, .csv.gz or .parquet",
        file=str(path),
    )


def check_regular_file(path: str | Path, what: str = "file") -> Path:
    """Refuse a missing path, a folder, a FIFO, a device or a socket (reading one hangs)."""
    p = Path(path)
    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        raise InputError("no such file", file=str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=str(path)) from None
    if stat.S_ISDIR(mode):
        raise InputError(f"is a folder, not a {what}", file=str(path))
    if not stat.S_ISREG(mode):
        kind = "a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "not a regular file"
        raise InputError(f"is {kind}, not a {what}", file=str(path))
    if not os.access(p, os.R_OK):
        raise InputError("cannot read: permission denied", file=str(path))
    return p


def open_binary(path: Path) -> IO[bytes]:
    """The file's bytes, decompressed for gzip."""
    if input_format(path) == "csv.gz":
        return gzip.open(path, "rb")  # type: ignore[return-value]
    return path.open("rb")


@dataclass(frozen=True, kw_only=True)
class Dialect:
    """What the first lines of a CSV file say.

    Attributes
    ----------
    names : list of str
        Column names, unquoted and stripped.
    delimiter : str
    decimal_comma : bool
        Numbers are written ``0,01`` (only with ``;`` or tab delimiters).
    bom : bool
        The file starts with a UTF-8 byte-order mark.
    """

    names: list[str]
    delimiter: str
    decimal_comma: bool
    bom: bool


def sniff_csv(path: Path) -> Dialect:
    """Read the header and guess the delimiter from the first lines (see the module)."""
    file = str(path)
    try:
        with open_binary(path) as fh:
            head = fh.read(_SAMPLE_BYTES)
    except (OSError, EOFError) as exc:  # gzip.BadGzipFile is an OSError
        raise InputError(f"cannot read: {exc}", file=file) from None
    if not head:
        raise InputError("empty file", file=file)
    bom = head.startswith(b"\xef\xbb\xbf")
    if bom:
        head = head[3:]
    if b"\x00" in head:
        raise InputError("not a CSV text file (binary data)", file=file)
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start >= len(head) - 4:  # just a character cut at the sample's end
            text = head[: exc.start].decode("utf-8")
        else:
            text = _windows_1252(head, file)
    lines = text.splitlines()
    if len(head) == _SAMPLE_BYTES and len(lines) > 1:
        lines = lines[:-1]  # the last line may be cut
    lines = [ln for ln in lines if ln.strip()][:20]
    if not lines:
        raise InputError("empty file (no header line)", file=file)
    best: tuple[int, str] = (0, ",")
    for d in _DELIMITERS:
        try:
            rows = list(csv.reader(lines, delimiter=d))
        except csv.Error:
            continue
        widths = {len(r) for r in rows}
        if len(widths) == 1 and rows[0] and len(rows[0]) > best[0] and len(rows[0]) > 1:
            best = (len(rows[0]), d)
    delimiter = best[1]
    try:
        header = next(csv.reader(lines[:1], delimiter=delimiter, skipinitialspace=True))
    except csv.Error as exc:
        raise InputError(f"unreadable header line: {exc}", file=file, row=0) from None
    names = [_unquoted(n) for n in header]
    if not any(names):
        raise InputError("empty file (no header line)", file=file)
    decimal_comma = False
    if delimiter != ",":
        body = list(csv.reader(lines[1:], delimiter=delimiter))
        cells = [c.strip() for r in body for c in r]
        decimal_comma = any(_is_decimal_comma(c) for c in cells) and not any(
            _is_decimal_point(c) for c in cells
        )
    return Dialect(names=names, delimiter=delimiter, decimal_comma=decimal_comma, bom=bom)


def _windows_1252(head: bytes, file: str) -> str:
    """The first lines of a CSV file that is not UTF-8, read as Windows-1252 (Excel's
    "CSV" on a Western-European Windows: ``Temp_°C`` in a header): only the header's
    names are decoded (pyarrow reads the counters' cells, digits, by position), so a
    name is the only thing the encoding can change. Not Windows-1252 either: refused,
    naming the row of the first byte that is not text."""
    try:
        return head.decode("cp1252")
    except UnicodeDecodeError as exc:
        row = head[: exc.start].count(b"\n")
        raise InputError(
            f"not a CSV text file: byte 0x{head[exc.start]:02x} is neither UTF-8 nor "
            "Windows-1252 text (binary data?)",
            file=file,
            row=row,
        ) from None


def _unquoted(name: str) -> str:
    """A header name without the spaces around it, nor quotes the csv module kept."""
    name = name.strip()
    if len(name) >= 2 and name[0] == name[-1] == '"':
        name = name[1:-1].strip()
    return name


def _is_decimal_comma(cell: str) -> bool:
    head, sep, tail = cell.lstrip("+-").partition(",")
    return bool(sep) and head.isdigit() and tail.isdigit()


def _is_decimal_point(cell: str) -> bool:
    head, sep, tail = cell.lstrip("+-").partition(".")
    return bool(sep) and head.isdigit() and tail.isdigit()


def text_lines(path: Path) -> io.TextIOWrapper:
    """The file as text lines for the csv module (BOM dropped, gzip decompressed)."""
    return io.TextIOWrapper(open_binary(path), encoding="utf-8-sig", errors="replace", newline="")
