"""The rig's programs (the console scripts of ``setup.py``): the stop signals are caught
first thing, before any heavy import.

A program imports for up to a second (rclpy, numpy, the law). A stop signal in that time
met Python's own SIGINT handler, whose ``KeyboardInterrupt`` is raised inside whatever
import runs then: a traceback, or, when a library's ``try``/``except`` around an optional
import swallows it, a signal lost without a word (the recorder ran on until a second
Ctrl-C). Here the first stop signal is only kept (:func:`early_stop_signal`), until the
program's own stop handling takes it over: :class:`tether_rig.runtime.StopGuard` in a node
(which then stops as soon as the node is built), :func:`tether_hil.cli.main` in the tools
(which then exits with ``128 + signal`` and one line). This module imports nothing heavy.
Before it runs, :mod:`tether_rig.early_mask` keeps the signals blocked from the
interpreter's start (the ROS wheels re-execute it once).
"""
from __future__ import annotations

import contextlib
import importlib
import signal
from typing import Any, Callable, Iterator, Optional

from tether_rig.process import STOP_SIGNALS

_received: list[int] = []  # the first stop signal, once one came
_previous: dict[int, Any] = {}  # the dispositions before catch_early


def _keep(signum: int, frame: object) -> None:
    if not _received:
        _received.append(signum)


def catch_early() -> None:
    """Keep the first stop signal from now on, instead of acting on it."""
    for signum in STOP_SIGNALS:
        previous = signal.signal(signum, _keep)
        _previous.setdefault(signum, previous)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)  # tether_rig.early_mask


def early_stop_signal() -> Optional[int]:
    """The first stop signal since :func:`catch_early`, or None."""
    return _received[0] if _received else None


def release_early() -> Optional[int]:
    """Give the stop signals back their dispositions from before :func:`catch_early`; the
    signal kept meanwhile, or None."""
    for signum, previous in _previous.items():
        signal.signal(signum, previous)
    _previous.clear()
    return early_stop_signal()


class Stopped(BaseException):
    """SIGTERM or SIGHUP reached a tool: raised where it runs, as Python raises
    KeyboardInterrupt for SIGINT, so that the tool ends with one line (no library's
    ``except Exception`` takes it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _raise_stopped(signum: int, frame: object) -> None:
    raise Stopped(signum)


@contextlib.contextmanager
def stop_raises() -> Iterator[None]:
    """Inside, SIGTERM and SIGHUP raise :class:`Stopped` (those at their default action:
    an ignored one stays ignored)."""
    previous = {signum: signal.signal(signum, _raise_stopped)
                for signum in (signal.SIGTERM, signal.SIGHUP)
                if signal.getsignal(signum) is signal.SIG_DFL}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def ignoring_stop_signals() -> Iterator[None]:
    """Inside, the stop signals are ignored."""
    previous = {signum: signal.signal(signum, signal.SIG_IGN) for signum in STOP_SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _program(module: str) -> Callable[[], Any]:
    """The console script that runs ``module.main()`` with the stop signals caught first."""
    def main() -> Any:
        catch_early()
        try:
            return importlib.import_module(module).main()
        finally:  # the work is over: a late stop signal cannot cut the exit short
            for signum in STOP_SIGNALS:
                signal.signal(signum, signal.SIG_IGN)
    main.__doc__ = f'{module}.main(), the stop signals caught before its imports'
    main.module = module  # type: ignore[attr-defined]
    return main


plant = _program('tether_sim.node')
controller = _program('tether_controller.node')
recorder = _program('tether_hil.rig.recorder')
view = _program('tether_hil.rig.view_node')
plant_recorder = _program('tether_hil.rig.inprocess')
tether_hil = _program('tether_hil.cli')

__all__ = ['catch_early', 'early_stop_signal', 'release_early', 'Stopped', 'stop_raises',
           'ignoring_stop_signals',
           'plant', 'controller',
           'recorder', 'view', 'plant_recorder', 'tether_hil']
