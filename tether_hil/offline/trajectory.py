"""A closed-loop run as arrays (:class:`Trajectory`), what the offline loop makes and the
metrics, the plots and the offline bag read.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from tether_sim.model import TetherSystem

Progress = Callable[[int, int], None]  # (done, total)


def duration_text(seconds: float) -> str:
    """A time left as people say it: ``42 s`` below two minutes, else ``3.5 min``."""
    return f'{seconds:.0f} s' if seconds < 120.0 else f'{seconds / 60.0:.1f} min'


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop run: N steps, N + 1 states."""

    stamps_ns: np.ndarray  # (N + 1,) simulation time of each state [ns]
    states: np.ndarray  # (N + 1, 6) true states in STATE_NAMES order
    commanded: np.ndarray  # (N,) T the controller sent for states[k] [N]
    applied: np.ndarray  # (N,) T the plant held over step k [N]
    clamped: np.ndarray  # (N,) the law asked for more than the band
    measured: Optional[np.ndarray] = None  # (N + 1, 6) what the controller saw; None: states
    # the plant's physics (its truth) where it differs from the law's model; None: the law's
    truth: Optional[TetherSystem] = None
