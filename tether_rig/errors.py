"""The project's own error types (one module, as python-control's ``exception``).

The tools map exactly these to exit status 2 (bad input); anything else is a bug and keeps
its traceback.
"""
from __future__ import annotations


class TetherHilError(Exception):
    """Base of every error this project raises on purpose."""


class ConfigError(TetherHilError, ValueError):
    """Input the rig cannot run with; the message names parameter, value and rule."""


class DamagedBagError(TetherHilError, ValueError):
    """A bag that is cut, corrupt or edited after it was written: the bag tools exit 1."""
