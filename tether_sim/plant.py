"""The plant core: true and measured state, simulation clock, command path, ZOH integrator.

No ROS here; :mod:`tether_sim.node` wires it to topics and the offline simulator drives it
directly, so both run the same code, faults included (:mod:`tether_sim.faults`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tether_rig.errors import ConfigError
from tether_sim.faults import FaultInjector
from tether_sim.integrator import ZohIntegrator
from tether_sim.model import check_state
from tether_sim.params import PlantConfig

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class StepReport:
    """What one step (a control period, or a physics step at ``plant_rate``) did."""

    commanded_tension: float  # T requested of the command path [N]
    applied_tension: float  # T held over the step: after faults, actuator and band [N]
    clamped: bool
    events: frozenset = frozenset()  # fault events of the period (tether_sim.faults.EVENTS)


class Plant:
    """The simulated tether: true ``state`` and sensed ``measured`` at ``stamp_ns``;
    ``step`` advances one period."""

    def __init__(self, config: PlantConfig) -> None:
        self.config = config
        self.period_ns = config.step_ns  # one step: the control period, or 1 / plant_rate
        if self.period_ns <= 0:
            raise ConfigError(f'control_period = {config.control_period!r} s is below 1 ns')
        self.integrator = ZohIntegrator(config.system, self.period_ns / NS_PER_S)
        x0 = config.system.equilibrium_state() + np.asarray(config.initial_offset)
        check_state(x0, 'initial state (equilibrium + initial_offset)')
        self.nominal_tension = -config.system.nominal_tension_magnitude()
        self.faults = FaultInjector(config.faults, self.period_ns, self.nominal_tension,
                                    config.limits)
        self.state: tuple = tuple(float(v) for v in x0)
        self.measured: tuple = self.faults.measure(self.state)
        self.step_index = 0
        self.clamp_count = 0

    @property
    def stamp_ns(self) -> int:
        """Simulation time of ``state`` [ns], exact (an integer count of steps)."""
        return self.step_index * self.period_ns

    def step(self, tension: float) -> StepReport:
        """Hold T, through the command path (faults, actuator, band), for one step."""
        applied, clamped, events = self.faults.command_path(tension, self.stamp_ns)
        self.state = self.integrator.step(self.state, applied)
        self.measured = self.faults.measure(self.state)
        self.step_index += 1
        self.clamp_count += clamped
        return StepReport(tension, applied, clamped, events)
