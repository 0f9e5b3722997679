"""The plant node with its former realtime design: an rclpy steady-clock timer in the
executor instead of the loop thread (:mod:`tether_sim.loop`). Only for
``bench/realtime_loop.py``, which measures the two side by side; the same steps, messages,
accounting (:class:`tether_sim.loop.DeadlineSchedule`) and diagnostics.

Run as ``python bench/timer_plant.py --ros-args ...`` like ``python -m tether_sim.node``.
"""
from __future__ import annotations

import time

from tether_rig.names import PLANT_NODE
from tether_rig.runtime import run_node
from tether_sim.node import PlantNode


class TimerPlant(PlantNode):
    """Steps in a timer callback every wall period, as the plant did before the loop."""

    def start_loop(self) -> None:
        self.scheduling = 'rclpy steady timer in the executor (bench/timer_plant.py)'
        self.create_timer(self.wall_step_ns() / 1e9, self.timer_tick, clock=self.steady)

    def timer_tick(self) -> None:
        with self.lock:
            self.schedule.begin(time.monotonic_ns())
            if self.realtime_step():
                return
        self.on_loop_end()  # the last step, or an unphysical state: stop here


if __name__ == '__main__':
    run_node(TimerPlant, PLANT_NODE)
