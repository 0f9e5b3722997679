"""The plant and the recorder in one process: recording that costs the loop little.

A separate recorder process takes every message of the loop off the wire again: on 2
cores it competes with the plant and the controller for the CPU and pulls a lockstep run to
about half the middleware's ping-pong rate (``BENCHMARKS.md``). Here, as rosbag2's
composable recorder does, the recording component lives in the plant's process:

* the plant (:class:`tether_sim.node.PlantNode`, given a tap) serializes each ``/clock``,
  ``tether/state_true`` and ``tether/state`` message once, publishes those bytes and hands
  the same bytes to :meth:`tether_hil.recorder.Recorder.tap`, which writes them into the
  bag at once: the bag holds exactly what went on the wire, with the plant's simulation
  time as log time and the system time at publication as publish time;
* the recorder component (:class:`InProcessRecorder`, a :class:`tether_hil.recorder.Recorder`
  on the same executor) still subscribes to ``tether/tension_command`` with its three QoS
  (every publisher is recorded: the foreign-command detection and ``bag check``'s command
  integrity work as before) and to ``/diagnostics``; it logs them at the plant's simulation
  time, so it needs no ``/clock`` subscription (``use_sim_time`` stays off);
* the plant's parameters are read directly; the plant joins the executor (and so starts
  its loop) only once the controller's parameters are in the bag (or after
  ``PARAMETER_WAIT_S``), as the recorder node's deferred ``tether/state`` subscription
  holds a run that counts it: a run cannot end before those records are written.

Life cycle (:func:`tether_rig.runtime.run_node`, one process): bad parameters of either
node exit 2 before the bag is opened (the plant is built first); the plant's end
(``stop_after_steps``: 0, an unphysical state: 1) and SIGINT, SIGTERM, SIGHUP or the
parent's death finalise the bag before the process exits; SIGKILL leaves a bag for ``bag
recover``, as a killed recorder does. Run as ``python -m tether_hil.inprocess --ros-args
--params-file F``, with the plant's and the recorder's sections in F
(``tether-hil run --recording in-process``).
"""
from __future__ import annotations

from typing import Optional

from tether_hil.recorder import Recorder
from tether_rig import messages
from tether_rig.names import PLANT_NODE
from tether_rig.runtime import run_node
from tether_sim.node import PlantNode

TAPPED = frozenset({messages.CLOCK_TOPIC, messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC})


class InProcessRecorder(Recorder):
    """The recorder node with the plant node in its process (module docstring)."""

    def __init__(self) -> None:
        self.plant = PlantNode(tap=self.tap)  # first: its parameters are checked
        super().__init__(local=(self.plant,), tapped=TAPPED)

    def log_time_ns(self) -> int:
        """The plant's simulation time: what a recorder with use_sim_time would read."""
        return self.plant.plant.stamp_ns

    def states_released(self) -> None:
        """Start the plant: it joins this node's executor."""
        self.executor.add_node(self.plant)
        self.get_logger().info(f'{PLANT_NODE} started in this process')

    def close(self) -> None:
        """Finalise the bag (see :meth:`Recorder.close`), then let go of the plant."""
        try:
            super().close()
        finally:
            if self.plant.executor is not None:
                self.plant.executor.remove_node(self.plant)
            self.plant.destroy_node()


def main(args: Optional[list[str]] = None) -> None:
    run_node(InProcessRecorder, PLANT_NODE, args, finalise=InProcessRecorder.close)


if __name__ == '__main__':
    main()
