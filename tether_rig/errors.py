"""The project's own error types, under one root (as mcap's ``exceptions.py``).

The tools catch only :class:`TetherHilError`: exit status 2 for bad input, 1 for a damaged
bag, 3 for a solver or a run that failed; anything else is a bug and keeps its traceback.
A message is one line: :func:`shorten` makes it so.
"""
from __future__ import annotations

MESSAGE_LIMIT = 480  # [characters] of one error line
QUOTE_LIMIT = 120  # [characters] of one quoted value (a parameter, file content)


class TetherHilError(Exception):
    """Base of every error this project raises on purpose."""


class ConfigError(TetherHilError, ValueError):
    """Input the rig cannot run with; the message names parameter, value and rule."""


class DamagedBagError(TetherHilError, ValueError):
    """A bag that is cut, corrupt or edited after it was written: the bag tools exit 1."""


class SolverError(TetherHilError, RuntimeError):
    """A computation that found no valid result (a derivation, an optimum, an integration
    that left the model's domain): the tools exit 3."""


class RunError(TetherHilError, RuntimeError):
    """A run that failed on its way (a node, a worker or a cluster lost, a bag not
    written): the tools exit 3."""


def shorten(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` on one line (runs of white space, newlines too, as one space) and cut to
    ``limit`` characters: for a message that quotes a file or a library."""
    if '\n' in text or '\r' in text:
        text = ' '.join(text.split())
    return text if len(text) <= limit else f'{text[:limit]}... ({len(text)} characters)'


def quote(value: object, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` on one line, cut to ``limit`` characters."""
    return shorten(repr(value), limit)
