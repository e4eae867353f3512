"""The package's exception types.

Every failure the user can cause raises :class:`InputError` with a one-line
message naming the file, row and field; the CLI prints that line and exits
with status 2. :class:`TourError` means the solver produced something that is
not a tour: that is a bug, never a result.
"""

from __future__ import annotations


class JRAError(Exception):
    """Base class of every error raised on purpose by jra-jax."""


class InputError(JRAError, ValueError):
    """Bad input: a file, a row, a field or a parameter the user gave."""


class TourError(JRAError):
    """A sequence or edge set that is not a valid JRA tour."""


class SolverError(JRAError):
    """An optimisation back end failed in a way we could not recover from."""


class NoTourFound(InputError):
    """The construction heuristic found no tour avoiding the forbidden arcs.

    Not a proof: :func:`jra_jax.solve.solve` then hands the whole instance to
    the exact layer, which either finds a tour or proves there is none.
    """
