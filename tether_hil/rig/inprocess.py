"""The plant and the recorder in one process: recording that costs the loop little.

A separate recorder process takes every message of the loop off the wire again: on 2
cores it competes with the plant and the controller for the CPU and pulls a lockstep run to
about half the middleware's ping-pong rate (``BENCHMARKS.md``). Here, as rosbag2's
composable recorder does, the recording component lives in the plant's process:

* the plant (:class:`tether_sim.node.PlantNode`, given a tap) serializes each ``/clock``,
  ``tether/state_true`` and ``tether/state`` message once and publishes those bytes, and
  takes each ``tether/tension_command`` as bytes (a raw subscription) before decoding it;
  the tap hands the same bytes, with the plant's simulation time (the log time) and the
  system time of publication (for a command, its DDS source timestamp), to a
  :class:`tether_hil.rig.inprocess_queue.TapQueue`: the bag holds exactly what went on the wire,
  and the plant's loop pays a queue put per message;
* the plant spins its own executor in a thread of its own
  (:class:`tether_hil.rig.inprocess_queue.LoopThread`), so its wait set is what it was in its own
  process and the recording runs beside the loop, not in it;
* the recorder component (:class:`InProcessRecorder`, a :class:`tether_hil.rig.recorder.Recorder`
  on the main thread's executor, the only writer of the bag) writes the queue into the bag
  every ``CHECK_S`` (no wake-up per message) and before anything else it writes, so the bag
  keeps the order in which the plant sent and received; it subscribes to ``/diagnostics``
  only, with ``use_sim_time`` off (its log time is the plant's simulation time);
* commands: the bag holds every command that reached the plant, from any publisher the
  plant's subscription matches (reliable, volatile or transient-local: the controller, a
  rogue node, a NaN flood), so the plant's foreign-command count and ``bag check``'s
  command integrity see the same commands. A best-effort publisher, which the plant never
  hears, is not recorded (the recorder node's best-effort witness records it);
* the plant's parameters are read directly; the plant's thread starts (and so its loop)
  only once the controller's parameters are in the bag (or after ``PARAMETER_WAIT_S``), as
  the recorder node's deferred ``tether/state`` subscription holds a run that counts it:
  a run cannot end before those records are written.

Life cycle (:func:`tether_rig.runtime.run_node` on the main thread): bad parameters of
either node exit 2 before the bag is opened (the plant is built first); what ends the
plant's thread (``stop_after_steps``: 0, an unphysical state: 1, a crash: 3) is raised on
the main thread within ``CHECK_S``; that and SIGINT, SIGTERM, SIGHUP or the parent's death
stop the plant's thread and finalise the bag before the process exits; SIGKILL leaves a
bag for ``bag recover``, as a killed recorder does. Run as ``python -m
tether_hil.rig.inprocess --ros-args --params-file F``, with the plant's and the recorder's
sections in F (``tether-hil run --recording in-process``).
"""
from __future__ import annotations

from typing import Optional

from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor

from tether_hil.rig.inprocess_queue import LoopThread, Tapped, TapQueue
from tether_hil.rig.recorder import Recorder
from tether_rig import messages
from tether_rig.names import PLANT_NODE
from tether_rig.runtime import run_node
from tether_sim.node import PlantNode

TAPPED = frozenset({messages.CLOCK_TOPIC, messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC,
                    messages.COMMAND_TOPIC})
SPIN_S = 0.1  # [s] the plant thread's longest wait: how soon it sees a stop
CHECK_S = 0.05  # [s] how often the main thread looks whether the plant's thread has ended


class InProcessRecorder(Recorder):
    """The recorder node with the plant node in its process (module docstring)."""

    def __init__(self) -> None:
        self.plant = PlantNode(tap=self._tap)  # first: its parameters are checked
        super().__init__(local=(self.plant,), tapped=TAPPED)
        self._taps = TapQueue()
        self._plant_executor = SingleThreadedExecutor()
        self._plant_executor.add_node(self.plant)
        self._loop = LoopThread(lambda: self._plant_executor.spin_once(timeout_sec=SPIN_S),
                                PLANT_NODE)
        self.create_timer(CHECK_S, self._check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _tap(self, topic: str, data: bytes, publish_time_ns: int) -> None:
        """The plant's thread: queue what the plant has just sent or received."""
        self._taps.put(Tapped(topic, data, self.plant.plant.stamp_ns, publish_time_ns))

    def _check(self) -> None:
        """Write what the plant has queued; raise what ended its thread."""
        self._drain()
        self._loop.raise_if_ended()

    def _write_tapped(self, item: Tapped) -> None:
        super().record(*item)

    def _drain(self) -> None:
        self._taps.drain(self._write_tapped)

    def record(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """What the plant published before, first."""
        self._drain()
        super().record(topic, data, log_time_ns, publish_time_ns)

    def log_time_ns(self) -> int:
        """The plant's simulation time: what a recorder with use_sim_time would read."""
        return self.plant.plant.stamp_ns

    def states_released(self) -> None:
        """Start the plant's thread."""
        self._loop.start()
        self.get_logger().info(f'{PLANT_NODE} started in this process')

    def close(self) -> None:
        """Stop the plant's thread, then write what it published and finalise the bag (see
        :meth:`Recorder.close`)."""
        try:
            if not self._loop.stop():
                self.get_logger().warning(f'{PLANT_NODE} did not stop; finalising the bag '
                                          'without waiting for it')
            self._drain()
            super().close()
        finally:
            self._plant_executor.shutdown(timeout_sec=0)
            self.plant.destroy_node()


def main(args: Optional[list[str]] = None) -> None:
    run_node(InProcessRecorder, PLANT_NODE, args, finalise=InProcessRecorder.close)


if __name__ == '__main__':
    main()
