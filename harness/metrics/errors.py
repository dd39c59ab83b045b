"""Errors raised by the scoring maths when the input cannot be scored (not programming errors).

The CLI turns them into a one-line message and exit code 2; an episode turns them into `error`.
"""

from __future__ import annotations


class ScoringError(ValueError):
    """The trajectories given cannot be scored as asked; the message says why and what to try."""


class AssociationError(ScoringError):
    """No (or too few) poses of the two trajectories match in time."""


class AlignmentError(ScoringError):
    """The alignment asked for is undetermined (too few, coincident or collinear positions)."""


class PairingError(ScoringError):
    """RPE found no pose pairs for the delta asked for."""
