"""An environment that keeps ROS 2 discovery on this machine and away from other sessions.

Tests, CI and the default ``tether-hil run`` start several nodes; they must find each other
and nothing else. :func:`isolated_env` gives them

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (and no ``ROS_LOCALHOST_ONLY``, its deprecated
  predecessor, nor ``ROS_STATIC_PEERS``), so DDS discovery stays on this host;
* a ``ROS_DOMAIN_ID`` reserved for this process as ``domain_coordinator`` reserves one (a
  bound local port ``PORT_BASE + domain``), so two test sessions or runs on one machine do
  not hear each other. The bound socket is also handed to every child the supervisor
  starts (:func:`reservation_fds`), so the domain stays reserved until the last node on it
  has exited, not only until this process has: a run killed with SIGKILL, whose nodes take
  a moment to stop by themselves, cannot have its domain given to the next run meanwhile;
* ``ROS_LOG_DIR`` in a temporary folder, so runs do not write into ``~/.ros``;
* no ``_ROS_WHEELS_BOOTSTRAP_COMPLETE``: the ROS wheels re-execute Python once to set
  ``LD_LIBRARY_PATH``, and an inherited flag without that path breaks a child's imports.

Pure Python: no ROS client library is imported here.
"""
from __future__ import annotations

import atexit
import os
import shutil
import socket
import tempfile
from typing import Mapping, Optional

from domain_coordinator.impl import PORT_BASE

from tether_hil.rig import domain_lock
from tether_rig.errors import RunError

BOOTSTRAP_FLAG = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'
DROPPED = (BOOTSTRAP_FLAG, 'ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS')

DOMAINS = range(1, 101)  # domain_coordinator's
_reservation: Optional[socket.socket] = None
_domain_id: Optional[int] = None
_log_dir: Optional[str] = None


def session_domain_id() -> int:
    """A ROS_DOMAIN_ID (1..100) reserved for the rest of this process's life (and of the
    children it passes :func:`reservation_fds` to)."""
    global _domain_id, _reservation
    if _domain_id is None:
        for domain in DOMAINS:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            try:
                sock.bind(('', PORT_BASE + domain))
            except OSError:  # reserved by another process (or the port is in use)
                sock.close()
                continue
            _domain_id, _reservation = domain, sock
            break
        else:
            raise RunError(f'no free ROS_DOMAIN_ID in {DOMAINS.start}..{DOMAINS.stop - 1} '
                           f'(each is the local port {PORT_BASE} + domain)')
    return _domain_id


def reservation_fds() -> tuple[int, ...]:
    """The file descriptors that hold this process's domain reservation and its domain
    locks (:mod:`tether_hil.rig.domain_lock`), for a child's ``pass_fds`` (empty before
    :func:`session_domain_id` and any lock)."""
    own = () if _reservation is None else (_reservation.fileno(),)
    return own + domain_lock.held_fds()


def session_log_dir() -> str:
    """A temporary ROS_LOG_DIR, removed when this process exits."""
    global _log_dir
    if _log_dir is None:
        _log_dir = tempfile.mkdtemp(prefix='tether_hil_roslog_')
        atexit.register(shutil.rmtree, _log_dir, True)
    return _log_dir


def isolated_env(base: Mapping[str, str] = os.environ) -> dict[str, str]:
    """A copy of ``base`` with the isolation settings of the module docstring."""
    env = {k: v for k, v in base.items() if k not in DROPPED}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(session_domain_id())
    env['ROS_LOG_DIR'] = session_log_dir()
    return env


def isolate_this_process() -> dict[str, str]:
    """Apply :func:`isolated_env` to ``os.environ`` (before rclpy starts here), so this
    process and every child it starts find each other and nothing else; the environment."""
    env = isolated_env(os.environ)
    for key in set(os.environ) - set(env):
        del os.environ[key]
    os.environ.update(env)
    return env


__all__ = ['isolated_env', 'isolate_this_process', 'session_domain_id', 'reservation_fds',
           'session_log_dir', 'BOOTSTRAP_FLAG']
