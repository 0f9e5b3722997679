"""One run per ROS domain and namespace on this machine: a lock the kernel releases.

``tether-hil run`` takes :func:`hold` for its ROS_DOMAIN_ID and namespace before any node
starts: an exclusive ``flock`` on ``LOCK_DIR/domain-N[-NAMESPACE].lock`` (``LOCK_DIR``:
``$TETHER_HIL_LOCK_DIR``, default ``/tmp/tether_hil-locks``, shared by every user), with
the holder's PID written in it. The descriptor is handed to every node the run starts
(:func:`held_fds`, like the domain reservation of :mod:`tether_hil.rig.ros_env`), so the
lock lasts until the run and its last node have exited, however they end (SIGKILL too: the
kernel drops a flock with the last descriptor). Two runs with different namespaces may
share a domain; a second run on a held domain and namespace is refused with one line.
"""
from __future__ import annotations

import fcntl
import os
from pathlib import Path

from tether_rig.errors import ConfigError

LOCK_DIR_ENV = 'TETHER_HIL_LOCK_DIR'
DEFAULT_LOCK_DIR = '/tmp/tether_hil-locks'
_held: dict[tuple[int, str], int] = {}  # (domain, namespace) -> the locked descriptor


def lock_dir() -> Path:
    return Path(os.environ.get(LOCK_DIR_ENV) or DEFAULT_LOCK_DIR)


def lock_path(domain: int, namespace: str) -> Path:
    """The lock file of ``domain`` and ``namespace`` (``/sat1`` -> ``domain-5-sat1.lock``,
    the root namespace ``domain-5.lock``; ``-`` is never in a ROS name)."""
    suffix = ''.join(f'-{part}' for part in namespace.strip('/').split('/') if part)
    return lock_dir() / f'domain-{domain}{suffix}.lock'


def hold(domain: int, namespace: str) -> int:
    """Lock ``domain`` and ``namespace`` for this process (and the children given
    :func:`held_fds`); the descriptor. ConfigError naming the holder's PID if another run
    holds them."""
    if (domain, namespace) in _held:
        return _held[domain, namespace]
    path = lock_path(domain, namespace)
    try:
        if not path.parent.is_dir():
            path.parent.mkdir(parents=True, exist_ok=True)
            os.chmod(path.parent, 0o1777)  # every user's runs lock here, as in /tmp
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        if os.fstat(fd).st_uid == os.getuid():
            os.fchmod(fd, 0o666)  # past the umask: another user's run locks it too
    except OSError as err:
        raise ConfigError(f'cannot take the lock {path} of ROS_DOMAIN_ID {domain} '
                          f'({err.strerror}); set {LOCK_DIR_ENV} to a writable folder') from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 32, 0).decode(errors='replace').strip() or 'unknown'
        os.close(fd)
        raise ConfigError(f'ROS_DOMAIN_ID {domain} with namespace '
                          f'{namespace} is held by another run on this machine (PID {holder}, '
                          f'lock {path}); give another --domain-id or --namespace') from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
    _held[domain, namespace] = fd
    return fd


def release(domain: int, namespace: str) -> None:
    """Close this process's descriptor of the lock (its nodes' copies, if any still run,
    keep it held until they exit)."""
    fd = _held.pop((domain, namespace), None)
    if fd is not None:
        os.close(fd)


def held_fds() -> tuple[int, ...]:
    """The descriptors of the locks this process holds, for a child's ``pass_fds``."""
    return tuple(_held.values())


__all__ = ['hold', 'release', 'held_fds', 'lock_path', 'lock_dir', 'LOCK_DIR_ENV',
           'DEFAULT_LOCK_DIR']
