"""Reading numeric text tables (TUM, KITTI, EuRoC csv) with errors that name the line.

The fast path is numpy's C parser on the whole file; only when it fails, or a value is bad, does a
slow pass walk the lines to say exactly which line and column is wrong.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path

import numpy as np

from harness.formats.errors import TrajectoryFileError

COMMENT = "#"


def read_text(path: str | os.PathLike) -> str:
    """The file's text (a UTF-8 byte-order mark dropped); TrajectoryFileError if it cannot be read."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TrajectoryFileError(path, None, "no such file") from None
    except IsADirectoryError:
        raise TrajectoryFileError(path, None, "is a directory, not a trajectory file") from None
    except PermissionError:
        raise TrajectoryFileError(path, None, "permission denied") from None
    except UnicodeDecodeError as e:
        raise TrajectoryFileError(path, None, f"not a text file (byte {e.start} is not UTF-8)") from None
    return text[1:] if text.startswith("\ufeff") else text


def _data_lines(text: str):
    """(line number, fields text) of each line holding data: comments and blank lines skipped."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        body = line.split(COMMENT, 1)[0].strip()
        if body:
            yield lineno, body


def _split(body: str, delimiter: str | None) -> list[str]:
    return [f.strip() for f in body.split(delimiter)] if delimiter else body.split()


def line_of_row(text: str, row: int) -> int:
    """1-based line number of data row `row` (0-based, comments and blank lines not counted)."""
    for k, (lineno, _) in enumerate(_data_lines(text)):
        if k == row:
            return lineno
    raise IndexError(f"data row {row} not in text")


def _column_name(names: tuple[str, ...], c: int) -> str:
    return f"column {c + 1} ({names[c]})" if c < len(names) else f"column {c + 1}"


def _diagnose(path, text: str, delimiter: str | None, ncols: int | None, min_cols: int | None,
              names: tuple[str, ...], what: str) -> TrajectoryFileError:
    """Walk the lines to find the first one numpy could not parse, and say why."""
    expected = None
    for lineno, body in _data_lines(text):
        fields = _split(body, delimiter)
        n = len(fields)
        if ncols is not None and n != ncols:
            return TrajectoryFileError(path, lineno, f"{n} columns, {what} needs {ncols} ({' '.join(names)})")
        if min_cols is not None and n < min_cols:
            return TrajectoryFileError(
                path, lineno, f"{n} columns, {what} needs at least {min_cols} ({', '.join(names[:min_cols])})"
            )
        if expected is None:
            expected = n
        elif n != expected:
            return TrajectoryFileError(path, lineno, f"{n} columns where the lines before have {expected}")
        for c, f in enumerate(fields):
            if f == "":
                return TrajectoryFileError(path, lineno, f"{_column_name(names, c)} is empty")
            try:
                float(f)
            except ValueError:
                return TrajectoryFileError(path, lineno, f"{_column_name(names, c)} is {f!r}, not a number")
    return TrajectoryFileError(path, None, f"cannot be parsed as {what}")


def read_table(
    path: str | os.PathLike,
    *,
    what: str,
    names: tuple[str, ...],
    ncols: int | None = None,
    min_cols: int | None = None,
    delimiter: str | None = None,
) -> tuple[np.ndarray, str]:
    """Parse a numeric table; returns (data (N, C) float64, the file's text for later line look-ups).

    what: the format's name for messages ("TUM"); names: the column names.
    ncols: exact column count required; min_cols: at least this many (extra columns are kept).
    delimiter: None for any whitespace, "," for csv. '#' starts a comment; blank lines are skipped.
    Raises TrajectoryFileError for an empty file, a wrong column count, text in a number column, and
    NaN or infinite values, naming the line.
    """
    text = read_text(path)
    try:
        with warnings.catch_warnings():
            # numpy warns on a file without data; we raise our own one-line error for that below
            warnings.simplefilter("ignore", UserWarning)
            data = np.loadtxt(io.StringIO(text), delimiter=delimiter, comments=COMMENT, ndmin=2, dtype=np.float64)
    except ValueError:
        raise _diagnose(path, text, delimiter, ncols, min_cols, names, what) from None
    if data.size == 0:
        raise TrajectoryFileError(path, None, f"no poses: the file is empty or holds only comments ({what} expected)")
    n = data.shape[1]
    if (ncols is not None and n != ncols) or (min_cols is not None and n < min_cols):
        raise _diagnose(path, text, delimiter, ncols, min_cols, names, what)
    finite = np.isfinite(data)
    if not finite.all():
        row = int(np.argmin(finite.all(axis=1)))
        col = int(np.argmin(finite[row]))
        raise TrajectoryFileError(
            path, line_of_row(text, row), f"{_column_name(names, col)} is {float(data[row, col])!r}: values must be finite"
        )
    return data, text


def check_times_increase(path, text: str, t: np.ndarray, what: str = "timestamp") -> None:
    """TrajectoryFileError at the first timestamp smaller than the one before it (equal is allowed)."""
    back = np.nonzero(np.diff(t) < 0)[0]
    if len(back):
        k = int(back[0]) + 1
        raise TrajectoryFileError(
            path, line_of_row(text, k),
            f"{what} {float(t[k])!r} is before the previous one {float(t[k - 1])!r}: timestamps must not go backwards",
        )


def check_quaternions(path, text: str, q: np.ndarray, names: str = "qx qy qz qw") -> None:
    """TrajectoryFileError at the first zero (norm < 1e-9) quaternion, which has no rotation."""
    norm = np.linalg.norm(q, axis=1)
    bad = np.nonzero(norm < 1e-9)[0]
    if len(bad):
        row = int(bad[0])
        raise TrajectoryFileError(path, line_of_row(text, row), f"zero quaternion ({names} all 0): no rotation")


def format_rows(data: np.ndarray, delimiter: str = " ") -> str:
    """Rows of floats with 17 significant digits, so a written file reads back bit for bit."""
    fmt = delimiter.join(["%.17g"] * data.shape[1])
    return "\n".join(fmt % tuple(row) for row in data.tolist()) + ("\n" if len(data) else "")
