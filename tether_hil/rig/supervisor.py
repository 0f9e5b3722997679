"""One process supervisor for ``tether-hil run``, the benchmarks and the test fixtures.

A :class:`Supervisor` starts each child in its own session (so a Ctrl-C in the terminal or
a signal to the supervisor's process group reaches only the supervisor, which stops the
children in its own order), with stdin closed and stdout and stderr in one log file, and
stops every child it started (SIGINT, then SIGKILL after ``grace_s``) on every way out of
its ``with`` block: the normal end, an exception, a test's teardown, and, inside
:meth:`Supervisor.catch_stop_signals`, SIGINT, SIGTERM or SIGHUP (the first raises
:class:`Interrupted`; later ones, while the children are being stopped, are noted and
ignored, so a second Ctrl-C cannot orphan a node or cut a bag short).

Every child starts with the stop signals at their default action, whatever this process
inherited: a shell starts a background job (``&``, ``nohup``) with SIGINT ignored, an
ignored disposition survives ``exec`` and ``Popen(restore_signals=True)`` does not reset
it, and a child that ignores SIGINT could only be killed. Likewise
:meth:`Supervisor.catch_stop_signals` leaves Python's ``default_int_handler`` behind, not an
inherited SIG_IGN.

A node child (``node=True``, the rig's nodes run by :func:`tether_rig.runtime.run_node`)
gets ``TETHER_HIL_PARENT_PID``, so it stops cleanly when the supervisor dies, even by
SIGKILL, and starts with the stop signals blocked, so a signal during its imports waits
for the runtime's handlers instead of raising KeyboardInterrupt.

Pure Python: no ROS client library is imported here.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator, Mapping, Optional, Sequence

from tether_hil.rig import ros_env
from tether_rig.process import (CRASH_MARK, DISK_FULL_MARK, EXIT_CONFIG, EXIT_DISK_FULL,
                                PARENT_PID_ENV, STOP_SIGNALS)

STOP_GRACE_S = 15.0  # SIGINT -> SIGKILL


def ignored_stop_signals() -> list[int]:
    """The stop signals this process ignores (inherited from a background job's shell)."""
    return [s for s in STOP_SIGNALS if signal.getsignal(s) is signal.SIG_IGN]


def _default_action(signums: Sequence[int]) -> Callable[[], None]:
    """A ``preexec_fn``: in the child, before ``exec``, ``signums`` back to SIG_DFL."""
    def reset() -> None:
        for signum in signums:
            signal.signal(signum, signal.SIG_DFL)
    return reset


def followers(parent_pid: int) -> dict[int, list[str]]:
    """PID -> command line of the processes still running that a Supervisor in
    ``parent_pid`` started as nodes (they carry ``TETHER_HIL_PARENT_PID=parent_pid``):
    none once it has stopped them."""
    mark = f'{PARENT_PID_ENV}={parent_pid}'.encode()
    found = {}
    for entry in Path('/proc').iterdir():
        try:
            if entry.name.isdigit() and mark in (entry / 'environ').read_bytes().split(b'\0'):
                argv = (entry / 'cmdline').read_bytes().decode(errors='replace')
                found[int(entry.name)] = argv.rstrip('\0').split('\0')
        except OSError:
            continue  # gone meanwhile, or not ours
    return found


class Interrupted(Exception):
    """A stop signal reached the supervisor; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def stop_process(popen: subprocess.Popen, grace_s: float) -> Optional[int]:
    """End a process we started: SIGINT (a clean ROS shutdown, as Ctrl-C), then SIGKILL if
    it is still running after ``grace_s`` [s]; its exit status (negative: the signal)."""
    if popen.poll() is None:
        popen.send_signal(signal.SIGINT)
        try:
            popen.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            popen.kill()
            popen.wait(timeout=grace_s)
    return popen.returncode


def last_line(text: str) -> str:
    """The line that says why a node ended: its crash line, else its last line."""
    lines = [line for line in text.splitlines() if line.strip()]
    marked = [line for line in lines if DISK_FULL_MARK in line or CRASH_MARK in line]
    return (marked or lines or [''])[-1].strip()


def exit_cause(code: Optional[int], log_text: str = '') -> str:
    """What an exit status means, in words, with the log's telling line where it helps."""
    if code is None:
        return 'still running'
    if code < 0:
        name = signal.Signals(-code).name if -code in signal.valid_signals() else '?'
        if -code == signal.SIGXFSZ:
            return (f'killed by signal {-code} ({name}): file size limit exceeded, '
                    'disk full (ulimit -f)')
        return f'killed by signal {-code} ({name})'
    line = last_line(log_text)
    if code == 0:
        return f'exited cleanly ({line})' if line else 'exited cleanly'
    if code == EXIT_CONFIG:
        return f'refused its parameters: {line}'
    if DISK_FULL_MARK in line:
        return 'disk full (EFBIG/ENOSPC): ' + line.split(DISK_FULL_MARK, 1)[1]
    if code == EXIT_DISK_FULL:  # its log could not take the line
        return 'disk full (EFBIG/ENOSPC): a write failed (no log line: the log is on it too?)'
    return f'crashed with status {code}: {line}'


@dataclass
class Child:
    """A process a :class:`Supervisor` started, with its combined output in ``log``."""

    name: str
    popen: subprocess.Popen
    log: Path
    args: list[str] = field(default_factory=list)
    started_ns: int = 0  # time.time_ns() just before the start (the log stamps use it)
    started_mono: float = 0.0

    @property
    def pid(self) -> int:
        return self.popen.pid

    def exited(self) -> Optional[int]:
        """The exit status once the process has ended, else None.

        The process is not reaped (WNOWAIT), so its /proc entry, with its final CPU times,
        stays readable until :meth:`stop` or :meth:`wait`.
        """
        if self.popen.returncode is not None:
            return self.popen.returncode
        info = os.waitid(os.P_PID, self.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        if info is None:
            return None
        return info.si_status if info.si_code == os.CLD_EXITED else -info.si_status

    def running(self) -> bool:
        return self.exited() is None

    def output(self) -> str:
        try:
            return self.log.read_text(errors='replace')
        except OSError:
            return ''

    def tail(self, lines: int = 12) -> str:
        return '\n'.join(self.output().splitlines()[-lines:])

    def cause(self) -> str:
        """Why it ended (or 'still running'), see :func:`exit_cause`."""
        return exit_cause(self.exited(), self.output())

    def wait(self, timeout: float) -> int:
        """The exit status; TimeoutError (with the output) if still running after
        ``timeout`` [s]."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
        raise TimeoutError(f'{self.name} (pid {self.pid}) still running after {timeout:g} s; '
                           f'output:\n{self.output()}')

    def stop(self, grace_s: float = STOP_GRACE_S) -> Optional[int]:
        """SIGINT, then SIGKILL after ``grace_s``; the exit status."""
        return stop_process(self.popen, grace_s)


class Supervisor:
    """Starts children, logs them to files in ``log_dir`` and stops them all at the end.

    Parameters
    ----------
    log_dir : Path
        Folder of the ``NAME.log`` files (created).
    env : mapping, optional
        The children's environment (default: this process's).
    grace_s : float
        How long [s] a stopped child has between SIGINT and SIGKILL.
    """

    def __init__(self, log_dir: Path, env: Optional[Mapping[str, str]] = None,
                 grace_s: float = STOP_GRACE_S) -> None:
        self.log_dir = Path(log_dir)
        self.env = dict(os.environ if env is None else env)
        self.grace_s = grace_s
        self.children: list[Child] = []
        self.signals: list[int] = []  # stop signals received inside catch_stop_signals
        self._catching = False
        self._raised = False
        self._starting = False
        self._stopping = False

    def __enter__(self) -> 'Supervisor':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def start(self, name: str, argv: Sequence[str], *, node: bool = False,
              env: Optional[Mapping[str, str]] = None) -> Child:
        """Start ``argv`` as ``name`` (log ``log_dir/NAME.log``, a second one with the same
        name gets ``NAME-2.log``); ``node``: a rig node (see the module docstring)."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        taken = sum(c.name == name for c in self.children)
        log = self.log_dir / (f'{name}.log' if not taken else f'{name}-{taken + 1}.log')
        child_env = dict(self.env if env is None else env)
        if node:
            child_env[PARENT_PID_ENV] = str(os.getpid())
        self._starting = True
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS) if node else None
        ignored = ignored_stop_signals()  # reset in the child only (none: no preexec_fn)
        try:
            with open(log, 'wb') as out:
                started_ns, started_mono = time.time_ns(), time.monotonic()
                popen = subprocess.Popen(list(argv), stdin=subprocess.DEVNULL, stdout=out,
                                         stderr=subprocess.STDOUT, env=child_env,
                                         start_new_session=True,
                                         pass_fds=ros_env.reservation_fds(),
                                         preexec_fn=_default_action(ignored) if ignored
                                         else None)
            child = Child(name, popen, log, list(argv), started_ns, started_mono)
            self.children.append(child)
        finally:
            if blocked is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
            self._starting = False
        self._raise_pending()
        return child

    def stop(self, children: Optional[Iterable[Child]] = None) -> dict[str, Optional[int]]:
        """Stop ``children`` in the given order (default: all, the last started first);
        name -> exit status. Stop signals that arrive meanwhile are ignored."""
        todo = list(reversed(self.children)) if children is None else list(children)
        stopping, self._stopping = self._stopping, True
        try:
            return {c.name: c.stop(self.grace_s) for c in todo}
        finally:
            self._stopping = stopping

    @contextlib.contextmanager
    def stopping(self) -> Iterator[None]:
        """Stop signals are noted and ignored inside: the shutdown sequence runs to its end."""
        stopping, self._stopping = self._stopping, True
        try:
            yield
        finally:
            self._stopping = stopping

    @contextlib.contextmanager
    def catch_stop_signals(self) -> Iterator['Supervisor']:
        """SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` once (not in the middle of
        :meth:`start`: right after it), are only noted after that or while stopping; the
        previous handlers come back at the end (an ignored SIGINT as Python's
        ``default_int_handler``: the tool stops on Ctrl-C). Main thread only."""
        previous = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}
        if previous[signal.SIGINT] is signal.SIG_IGN:
            previous[signal.SIGINT] = signal.default_int_handler
        self._catching = True
        try:
            yield self
        finally:
            self._catching = False
            for signum, handler in previous.items():
                signal.signal(signum, handler)

    def _on_signal(self, signum: int, frame: object) -> None:
        self.signals.append(signum)
        if not self._starting:
            self._raise_pending()

    def _raise_pending(self) -> None:
        """Interrupted for the first stop signal, once, unless stopping."""
        if self._catching and self.signals and not (self._raised or self._stopping):
            self._raised = True
            raise Interrupted(self.signals[0])


__all__ = ['Supervisor', 'Child', 'Interrupted', 'stop_process', 'exit_cause', 'followers',
           'STOP_GRACE_S']
