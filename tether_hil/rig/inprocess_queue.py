"""The pure parts of in-process recording (:mod:`tether_hil.rig.inprocess`): no ROS client.

* :class:`TapQueue` carries the bytes the plant has just published or received from the
  plant's thread to the recorder's, in order, each with its log and publish times;
* :class:`LoopThread` runs a node's executor in a thread of its own and hands what ended it
  (an exception, e.g. the plant's ``NodeStopped``) back to the main thread.
"""
from __future__ import annotations

import queue
import threading
from typing import Callable, NamedTuple, Optional

JOIN_TIMEOUT_S = 15.0  # [s] wall: the longest close() waits for the loop thread


class Tapped(NamedTuple):
    """One message: topic, CDR bytes, log time (the plant's simulation time when it sent or
    received it) and publish time (system time at publication) [ns]."""

    topic: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


class TapQueue:
    """Thread-safe FIFO from the plant's thread to the writing one, which :meth:`drain`\\ s
    it now and then (a timer: no wake-up per message) and before writing anything else, so
    a message is never written before one the plant handled ahead of it."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Tapped] = queue.SimpleQueue()

    def put(self, item: Tapped) -> None:
        self._queue.put(item)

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
