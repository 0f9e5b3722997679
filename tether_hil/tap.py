"""The pure parts of in-process recording (:mod:`tether_hil.inprocess`): no ROS client.

* :class:`TapQueue` carries the bytes the plant has just published from the plant's thread
  to the recorder's, in order, each with the times it was published at;
* :class:`LoopThread` runs a node's executor in a thread of its own and hands what ended it
  (an exception, e.g. the plant's ``NodeStopped``) back to the main thread.
"""
from __future__ import annotations

import queue
import threading
import time
from typing import Callable, NamedTuple, Optional

JOIN_TIMEOUT_S = 15.0  # [s] wall: the longest close() waits for the loop thread


class Tapped(NamedTuple):
    """One published message: topic, CDR bytes, log time (simulation time when published)
    and publish time (system time when published) [ns]."""

    topic: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


class TapQueue:
    """Thread-safe FIFO from a publishing thread to the writing one.

    ``wake`` is called after each :meth:`put` (a guard condition's ``trigger``): the writer
    then :meth:`drain`\\ s. The writer also drains before writing anything else it received,
    so a message is never written before one the plant published ahead of it.
    """

    def __init__(self, wake: Callable[[], None] = lambda: None,
                 wall_ns: Callable[[], int] = time.time_ns) -> None:
        self._queue: queue.SimpleQueue[Tapped] = queue.SimpleQueue()
        self._wake = wake
        self._wall_ns = wall_ns

    def put(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Queue ``data``, published on ``topic`` now, at simulation time ``log_time_ns``."""
        self._queue.put(Tapped(topic, data, log_time_ns, self._wall_ns()))
        self._wake()

    def drain(self, write: Callable[[Tapped], None]) -> int:
        """``write`` every queued message in order; how many."""
        n = 0
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return n
            write(item)
            n += 1


class LoopThread:
    """Call ``step()`` over and over in a daemon thread until :meth:`stop` or until it
    raises; :meth:`raise_if_ended` re-raises that exception in the caller's thread."""

    def __init__(self, step: Callable[[], None], name: str) -> None:
        self._step = step
        self._stop = threading.Event()
        self.ended: Optional[BaseException] = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    @property
    def started(self) -> bool:
        return self._thread.ident is not None

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._step()
        except BaseException as err:  # handed over, not lost: raise_if_ended re-raises it
            self.ended = err

    def raise_if_ended(self) -> None:
        if self.ended is not None:
            raise self.ended

    def stop(self, timeout_s: float = JOIN_TIMEOUT_S) -> bool:
        """Ask the loop to end after its current step and wait for it; False if it is
        still running after ``timeout_s``."""
        self._stop.set()
        if self.started:
            self._thread.join(timeout_s)
            return not self._thread.is_alive()
        return True


__all__ = ['Tapped', 'TapQueue', 'LoopThread']
