"""The process contract between the node runtime and a supervisor (pure: no ROS library).

:mod:`tether_rig.runtime` (in each node) and :mod:`tether_hil.rig.supervisor` (in the program
that starts the nodes) agree here on the exit statuses, the stop signals, the variable that
asks a node to follow its parent, and the prefixes of a crashed node's last log line.
"""
from __future__ import annotations

import signal

EXIT_OK = 0  # a clean stop: a stop signal, stop_after_steps, the parent gone
EXIT_FAILURE = 1  # the node's own failure (the plant: an unphysical state)
EXIT_CONFIG = 2  # parameters (or a bag path) it cannot run with; nothing was written
EXIT_CRASH = 3  # anything else; the last log line says what
EXIT_DISK_FULL = 5  # a write failed with EFBIG or ENOSPC (also when the log cannot say so)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
PARENT_PID_ENV = 'TETHER_HIL_PARENT_PID'  # the supervisor's PID: follow it
DISK_FULL_MARK = 'disk full: '  # last ERROR line of a node whose write failed (EFBIG, ENOSPC)
CRASH_MARK = 'crashed: '  # last ERROR line of a node that crashed otherwise
KEPT_MARK = 'kept the old bag '  # WARN line of a recorder that replaced it with nothing


def interrupted(signum: int) -> str:
    """Why a program stopped by the stop signal ``signum`` ended, in words."""
    return 'interrupted (Ctrl-C)' if signum == signal.SIGINT else \
        f'interrupted ({signal.Signals(signum).name})'
