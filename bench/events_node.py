"""Run a module with rclpy's EventsExecutor in place of SingleThreadedExecutor (a what-if).

    python bench/events_node.py MODULE [ARGS...]    # e.g. tether_sim.node --ros-args ...
    python bench/events_node.py SCRIPT.py [ARGS...]  # e.g. bench/pingpong.py ping ...

``rclpy.executors.SingleThreadedExecutor`` is replaced before the target is imported, so
the node's own executor (``tether_sim.node.run_node``) and ``rclpy.spin``'s global one are
the C++ ``rclpy.experimental.EventsExecutor``. Nothing else changes.
"""
from __future__ import annotations

import runpy
import sys
from typing import Optional

import rclpy.context
import rclpy.executors
from rclpy.experimental import EventsExecutor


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


def main() -> None:
    rclpy.executors.SingleThreadedExecutor = SpinOnceLoop
    target = sys.argv[1]
    sys.argv = [target, *sys.argv[2:]]
    if target.endswith('.py'):
        runpy.run_path(target, run_name='__main__')
    else:
        runpy.run_module(target, run_name='__main__', alter_sys=True)


if __name__ == '__main__':
    main()
