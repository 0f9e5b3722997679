"""The pure parts of in-process recording: the tap queue and the plant's loop thread."""
from __future__ import annotations

import threading
import time

import pytest

from tether_hil.rig.inprocess_queue import LoopThread, Tapped, TapQueue

DEADLINE_S = 10.0


def test_the_queue_hands_over_every_message_in_order_once():
    taps = TapQueue()
    items = [Tapped(f'/t{i % 3}', bytes([i]), i, 1000 + i) for i in range(10)]
    for item in items[:6]:
        taps.put(item)
    written: list[Tapped] = []
    assert taps.drain(written.append) == 6
    for item in items[6:]:
        taps.put(item)
    assert taps.drain(written.append) == 4
    assert taps.drain(written.append) == 0
    assert written == items


def test_the_queue_keeps_the_order_of_a_producer_thread_while_drained():
    taps = TapQueue()
    n = 5000

    def produce() -> None:
        for i in range(n):
            taps.put(Tapped('/tether/state', i.to_bytes(4, 'little'), i, i))
    producer = threading.Thread(target=produce)
    producer.start()
    written: list[int] = []
    deadline = time.monotonic() + DEADLINE_S
    while len(written) < n and time.monotonic() < deadline:
        taps.drain(lambda item: written.append(item.log_time_ns))
    producer.join(DEADLINE_S)
    assert written == list(range(n))


def test_the_loop_thread_steps_until_stopped():
    steps = []
    loop = LoopThread(lambda: (steps.append(1), time.sleep(0.001)), 'test')
    assert loop.stop()  # never started: nothing to wait for
    loop = LoopThread(lambda: (steps.append(1), time.sleep(0.001)), 'test')
    loop.start()
    deadline = time.monotonic() + DEADLINE_S
    while len(steps) < 5 and time.monotonic() < deadline:
        time.sleep(0.001)
    assert loop.stop(DEADLINE_S)
    count = len(steps)
    time.sleep(0.01)
    assert len(steps) == count >= 5
    loop.raise_if_ended()  # stopped, not ended by an exception: nothing to raise


class Stopped(Exception):
    pass


def test_what_ends_the_loop_thread_is_raised_in_the_caller():
    calls = []

    def step() -> None:
        calls.append(1)
        if len(calls) == 3:
            raise Stopped('plant done')
    loop = LoopThread(step, 'test')
    loop.start()
    deadline = time.monotonic() + DEADLINE_S
    while loop.ended is None and time.monotonic() < deadline:
        time.sleep(0.001)
    with pytest.raises(Stopped, match='plant done'):
        loop.raise_if_ended()
    assert loop.stop(DEADLINE_S)
    assert len(calls) == 3
