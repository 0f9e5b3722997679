"""One ordered stream from a topic that several subscriptions hear (pure: no ROS client).

The recorder hears ``tether/tension_command`` three times (see :mod:`tether_hil.rig.recorder`):
its primary subscription (reliable, transient-local: every message of the rig's controller,
in order, its history included) and two witnesses (reliable and best-effort volatile: any
other publisher too). Writing whatever arrives first would interleave the primary's
history with the witnesses' live copies, so the bag's order would depend on discovery.
Instead a primary message is written at once; a witness message waits ``hold_s`` of wall
time for the primary to deliver it, and is written as its own (a publisher the primary
does not hear) only if it did not. A message is identified by its source time, its
publication sequence number and its bytes; one already written is dropped, remembered
over ``window_ns`` of source time.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Mapping

Write = Callable[[bytes, Mapping[str, Any]], None]
HOLD_S = 5.0  # [s] wall: how long a witness's message waits for the primary's copy
WINDOW_NS = 10 * 1_000_000_000  # source time over which written messages are remembered


class Witnessed:
    """``primary`` and ``witness`` are the subscriptions' callbacks; :meth:`release` writes
    the witness messages whose hold is over (call it from a timer, and with
    ``everything=True`` before the bag is closed)."""

    def __init__(self, write: Write, hold_s: float = HOLD_S, window_ns: int = WINDOW_NS,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._write, self._hold_s, self._window_ns, self._clock = write, hold_s, window_ns, clock
        self._written: dict[tuple, None] = {}  # insertion-ordered: oldest first
        self._pending: dict[tuple, tuple[float, bytes, Mapping[str, Any]]] = {}

    @staticmethod
    def _key(data: bytes, info: Mapping[str, Any]) -> tuple:
        return info['source_timestamp'], info['publication_sequence_number'], data

    def _emit(self, key: tuple, data: bytes, info: Mapping[str, Any]) -> None:
        self._written[key] = None
        oldest = next(iter(self._written))
        while oldest[0] < key[0] - self._window_ns:
            del self._written[oldest]
            oldest = next(iter(self._written))
        self._write(data, info)

    def primary(self, data: bytes, info: Mapping[str, Any]) -> None:
        key = self._key(data, info)
        self._pending.pop(key, None)
        if key not in self._written:
            self._emit(key, data, info)

    def witness(self, data: bytes, info: Mapping[str, Any]) -> None:
        key = self._key(data, info)
        if key not in self._written and key not in self._pending:
            self._pending[key] = (self._clock() + self._hold_s, data, info)

    def release(self, everything: bool = False) -> None:
        now = self._clock()
        for key in [k for k, (due, _, _) in self._pending.items() if everything or due <= now]:
            _, data, info = self._pending.pop(key)
            if key not in self._written:
                self._emit(key, data, info)
