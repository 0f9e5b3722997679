"""A closed-loop run as arrays (:class:`Trajectory`), what the offline loop makes and the
metrics, the plots and the offline bag read.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop run: N steps, N + 1 states."""

    stamps_ns: np.ndarray  # (N + 1,) simulation time of each state [ns]
    states: np.ndarray  # (N + 1, 6) true states in STATE_NAMES order
    commanded: np.ndarray  # (N,) T the controller sent for states[k] [N]
    applied: np.ndarray  # (N,) T the plant held over step k [N]
    clamped: np.ndarray  # (N,) the law asked for more than the band
    measured: Optional[np.ndarray] = None  # (N + 1, 6) what the controller saw; None: states
