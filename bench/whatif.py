"""Run a node (or script) with rclpy changed under it: what-ifs for the lockstep loop.

    python bench/whatif.py [--events] [--bare] MODULE [ARGS...]  # e.g. tether_sim.node ...
    python bench/whatif.py [--events] [--bare] SCRIPT.py [ARGS...]

``--events``: ``rclpy.executors.SingleThreadedExecutor`` is replaced, before the target is
imported, by :class:`SpinOnceLoop` around the C++ ``rclpy.experimental.EventsExecutor``, so
the node's own executor (``tether_rig.runtime.run_node``) and ``rclpy.spin``'s global one are
event-driven. That executor fails on callbacks that take the message info (``SystemError:
null argument to internal routine`` in ``spin_once``: the recorder's, the in-process plant's
command tap), so ``--events`` also gives those callbacks a stand-in info: the receive time
as source timestamp, a counter as sequence number (:func:`without_message_info`).
``--bare``: ``Node.create_publisher`` and ``create_subscription`` get ``event_callbacks``
with ``use_default_callbacks=False`` unless the caller passes some, so no QoS event handler
(rclpy's default incompatible-QoS and incompatible-type warnings, one waitable each in every
wait set) is created. Nothing else changes.
"""
from __future__ import annotations

import inspect
import itertools
import runpy
import sys
import time
from typing import Optional

import rclpy.context
import rclpy.executors
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.experimental import EventsExecutor
from rclpy.node import Node


SPIN_ONCE_S = 0.1


class SpinOnceLoop:
    """An EventsExecutor whose ``spin`` is a loop of ``spin_once``.

    Its own ``spin``, and ``spin_once`` without a timeout (as ``rclpy.spin`` calls it),
    block in C++: the plant's timers never ran and SIGINT was not handled. Waits of at most
    ``SPIN_ONCE_S`` do both. Other calls go through.
    """

    def __init__(self, *, context: Optional[rclpy.context.Context] = None) -> None:
        self._context = context or rclpy.get_default_context()
        self._executor = EventsExecutor(context=self._context)

    def __getattr__(self, name: str):
        return getattr(self._executor, name)

    def spin_once(self, timeout_sec: Optional[float] = None) -> None:
        """At most ``SPIN_ONCE_S`` per call (rclpy.spin waits forever), so signals act."""
        limit = SPIN_ONCE_S if timeout_sec is None or timeout_sec < 0 else \
            min(timeout_sec, SPIN_ONCE_S)
        self._executor.spin_once(timeout_sec=limit)

    def spin(self) -> None:
        while self._context.ok():
            self.spin_once()


def without_default_event_handlers() -> None:
    """Patch :class:`rclpy.node.Node` as ``--bare`` says."""
    create_publisher, create_subscription = Node.create_publisher, Node.create_subscription

    def publisher(self, *args, **kwargs):
        kwargs.setdefault('event_callbacks',
                          PublisherEventCallbacks(use_default_callbacks=False))
        return create_publisher(self, *args, **kwargs)

    def subscription(self, *args, **kwargs):
        kwargs.setdefault('event_callbacks',
                          SubscriptionEventCallbacks(use_default_callbacks=False))
        return create_subscription(self, *args, **kwargs)
    Node.create_publisher, Node.create_subscription = publisher, subscription


def without_message_info() -> None:
    """Patch :class:`rclpy.node.Node` as ``--events`` says."""
    create_subscription = Node.create_subscription
    sequence = itertools.count(1)

    def subscription(self, msg_type, topic, callback, qos_profile, *args, **kwargs):
        try:
            inspect.signature(callback).bind(object(), object())
        except TypeError:
            return create_subscription(self, msg_type, topic, callback, qos_profile, *args,
                                       **kwargs)

        def with_info(msg):
            now = time.time_ns()
            callback(msg, {'source_timestamp': now, 'received_timestamp': now,
                           'publication_sequence_number': next(sequence),
                           'reception_sequence_number': 0})
        return create_subscription(self, msg_type, topic, with_info, qos_profile, *args,
                                   **kwargs)
    Node.create_subscription = subscription


def main() -> None:
    flags = {'--events': False, '--bare': False}
    args = sys.argv[1:]
    while args and args[0] in flags:
        flags[args.pop(0)] = True
    if flags['--events']:
        rclpy.executors.SingleThreadedExecutor = SpinOnceLoop
        without_message_info()
    if flags['--bare']:
        without_default_event_handlers()
    target = args[0]
    sys.argv = [target, *args[1:]]
    if target.endswith('.py'):
        runpy.run_path(target, run_name='__main__')
    else:
        runpy.run_module(target, run_name='__main__', alter_sys=True)


if __name__ == '__main__':
    main()
