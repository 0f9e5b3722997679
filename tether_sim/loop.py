"""The realtime plant loop's pure logic (no ROS): deadlines, overruns, period error, waiting.

The plant node (:mod:`tether_sim.node`) runs its realtime steps in a dedicated thread that
calls :func:`run_loop`; everything here is tested without DDS
(``test/unit/test_realtime_loop.py``).

:class:`DeadlineSchedule`
    Absolute deadlines ``anchor + k period`` on the steady clock [ns], so a late wake-up
    does not push the later steps back (no drift, unlike a relative sleep). A step that
    starts more than one period after its deadline is an *overrun*: it is counted and the
    schedule is re-anchored at that instant, so simulated time slips behind wall time
    instead of bursting to catch up. The *period error* is ``|t_k - t_{k-1} - period|``
    between consecutive step starts, kept in a :class:`~tether_sim.latency.LatencyHistogram`
    (bounded memory, percentiles within 1 %).
:class:`SpinMargin`
    How long before a deadline the sleep ends and the busy-wait begins. The OS wakes a
    sleeper late: a few hundred microseconds on a loaded machine, up to 2-6 ms on this
    virtual machine (its halted vCPU wakes slowly; ``bench/realtime_loop.py``). The margin
    follows the lateness it sees: it rises at once to a late wake-up plus ``SPIN_SLACK_NS``
    and decays back over ~``SPIN_DECAY_STEPS`` steps, never above a third of the period
    (the busy-wait's cost in CPU).
:func:`wait_until`
    Sleeps to ``deadline - margin``, then busy-waits the rest on the clock: the step starts
    within a clock read of its deadline whenever the sleep came back within the margin.
:func:`request_realtime`
    Asks for ``SCHED_FIFO`` at a priority for the calling thread and locks the process's
    memory (``mlockall``); says what was granted.
"""
from __future__ import annotations

import ctypes
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

from tether_rig.errors import ConfigError
from tether_sim.latency import LatencyHistogram

NS_PER_S = 1_000_000_000
SPIN_NS = 1_000_000  # the busy-wait before a deadline at the start (then SpinMargin adapts)
SPIN_SLACK_NS = 300_000  # the margin is at least the latest wake-up's lateness plus this
SPIN_DECAY_STEPS = 1024  # and decays by 1/this per step from a higher one
SPIN_SHARE = 3  # the margin is at most period / SPIN_SHARE (a third of a core busy at most)
MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h>
Clock = Callable[[], int]  # steady clock [ns]


@dataclass
class DeadlineSchedule:
    """Absolute deadlines every ``period_ns``, with overrun and period-error accounting."""

    period_ns: int
    anchor_ns: int = 0
    ticks: int = 0  # steps since the anchor
    steps: int = 0  # steps begun in all
    overruns: int = 0
    errors: LatencyHistogram = field(default_factory=LatencyHistogram)  # [s]
    _last_ns: Optional[int] = None  # start of the previous step

    def __post_init__(self) -> None:
        if isinstance(self.period_ns, bool) or not isinstance(self.period_ns, int) \
                or self.period_ns <= 0:
            raise ConfigError(f'period_ns = {self.period_ns!r}: must be an integer > 0')

    def start(self, now_ns: int) -> None:
        """Anchor the schedule at ``now_ns``: the first deadline is one period later."""
        self.anchor_ns, self.ticks, self._last_ns = now_ns, 0, now_ns

    @property
    def deadline_ns(self) -> int:
        """When the next step is due."""
        return self.anchor_ns + (self.ticks + 1) * self.period_ns

    def begin(self, now_ns: int) -> bool:
        """A step starts at ``now_ns``; account for it. Returns whether it is an overrun
        (then the schedule is re-anchored at ``now_ns``)."""
        self.steps += 1
        if self._last_ns is not None:
            self.errors.add(abs(now_ns - self._last_ns - self.period_ns) / NS_PER_S)
        self._last_ns = now_ns
        if now_ns - self.deadline_ns > self.period_ns:
            self.overruns += 1
            self.anchor_ns, self.ticks = now_ns, 0
            return True
        self.ticks += 1
        return False

    def summary(self) -> dict[str, str]:
        """Diagnostic values: ``overruns``, ``period_count`` and the period error
        ``period_err_{p50,p99,max}_ms`` (nan before two steps)."""
        values = {f'period_err_p{q}_ms': self.errors.percentile(q) * 1e3 for q in (50, 99)}
        values['period_err_max_ms'] = self.errors.max_s * 1e3 if self.errors.count \
            else float('nan')
        return {'overruns': str(self.overruns), 'period_count': str(self.errors.count)} \
            | {k: f'{v:.4f}' for k, v in values.items()}


@dataclass
class SpinMargin:
    """The busy-wait before each deadline [ns] for steps ``period_ns`` apart, adapted to
    the sleeps' lateness; a new ``period_ns`` takes effect at the next sleep."""

    period_ns: int
    ns: int = SPIN_NS
    late_max_ns: int = 0  # the latest wake-up seen (after the sleep's end)

    @property
    def ceiling_ns(self) -> int:
        return max(1, self.period_ns // SPIN_SHARE)

    def observe(self, late_ns: int) -> None:
        """A sleep came back ``late_ns`` after it was due (negative: early)."""
        self.late_max_ns = max(self.late_max_ns, late_ns)
        decayed = self.ns - self.ns // SPIN_DECAY_STEPS
        self.ns = min(max(late_ns + SPIN_SLACK_NS, decayed), self.ceiling_ns)

    def summary(self) -> dict[str, str]:
        """Diagnostic values: the margin now and the latest wake-up [ms]."""
        return {'spin_margin_ms': f'{self.ns / 1e6:.3f}',
                'wake_late_max_ms': f'{self.late_max_ns / 1e6:.3f}'}


def wait_until(deadline_ns: int, clock: Clock, sleep: Callable[[float], bool],
               margin: SpinMargin) -> Optional[int]:
    """Wait for ``deadline_ns`` on ``clock``: ``sleep(seconds)`` (True: stop asked, e.g.
    :meth:`threading.Event.wait`) to ``margin.ns`` before it, then busy-wait; the margin
    learns how late the sleep came back. Returns the clock at the end, or None when the
    sleep was told to stop."""
    now = clock()
    wake_ns = deadline_ns - min(margin.ns, margin.ceiling_ns)
    if wake_ns > now:
        if sleep((wake_ns - now) / NS_PER_S):
            return None
        now = clock()
        margin.observe(now - wake_ns)
    while now < deadline_ns:
        now = clock()
    return now


def run_loop(schedule: DeadlineSchedule, step: Callable[[], bool], stop: threading.Event,
             lock: threading.Lock, margin: SpinMargin,
             clock: Clock = time.monotonic_ns) -> None:
    """Call ``step()`` at each deadline of ``schedule`` (started by the caller) until it
    returns False or ``stop`` is set. ``lock`` is held around the accounting and the step
    (the caller's other threads take it to touch the same state)."""
    while not stop.is_set():
        now = wait_until(schedule.deadline_ns, clock, stop.wait, margin)
        if now is None:
            return
        with lock:
            schedule.begin(now)
            if not step():
                return


def process_threads() -> list[int]:
    """The thread ids of this process (Linux: /proc/self/task)."""
    return sorted(int(tid) for tid in os.listdir('/proc/self/task'))


def request_realtime(priority: int, threads: Sequence[int] = (0,)) -> str:
    """Ask for ``SCHED_FIFO`` at ``priority`` (1..99) for ``threads`` (0: the calling one)
    and lock the process's memory; return what was granted, as one line (0: nothing
    asked)."""
    if priority == 0:
        return 'normal scheduling (realtime_priority 0)'
    refused = []
    for tid in threads:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, AttributeError) as err:
            refused.append(err)
    what = 'the calling thread' if list(threads) == [0] else f'{len(threads)} threads'
    if refused:
        sched = f'SCHED_FIFO priority {priority} refused for {len(refused)} of {what} ' \
            f'({refused[0]})'
    else:
        sched = f'SCHED_FIFO priority {priority} granted ({what})'
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
        lock = 'memory locked'
    else:
        lock = f'mlockall refused ({os.strerror(ctypes.get_errno())})'
    return f'{sched}, {lock}'
