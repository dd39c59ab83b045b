"""The error every trajectory reader raises for input it cannot use."""

from __future__ import annotations

import os


class TrajectoryFileError(ValueError):
    """A trajectory file that cannot be read: which file, which line (1-based, or None), what is wrong.

    str(err) is the one line the CLI prints: "FILE:LINE: problem" (or "FILE: problem").
    """

    def __init__(self, path: str | os.PathLike, line: int | None, problem: str):
        self.path = str(path)
        self.line = line
        self.problem = problem
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {problem}")
