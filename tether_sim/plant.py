"""The plant core: state, simulation clock, actuator limits and the ZOH integrator.

No ROS here; :mod:`tether_sim.node` wires it to topics and the offline simulator drives it
directly, so both run the same code.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tether_sim.integrator import ZohIntegrator
from tether_sim.model import check_state
from tether_sim.params import PlantConfig

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class StepReport:
    """What one control period did."""

    commanded_tension: float  # T requested [N]
    applied_tension: float  # T after the actuator limits [N]
    clamped: bool


class Plant:
    """The simulated tether: ``state`` at ``stamp_ns``; ``step`` advances one period."""

    def __init__(self, config: PlantConfig) -> None:
        self.config = config
        self.period_ns = round(config.control_period * NS_PER_S)
        if self.period_ns <= 0:
            raise ValueError(f'control_period = {config.control_period!r} s is below 1 ns')
        self.integrator = ZohIntegrator(config.system, self.period_ns / NS_PER_S)
        x0 = config.system.equilibrium_state() + np.asarray(config.initial_offset)
        check_state(x0, 'initial state (equilibrium + initial_offset)')
        self.state: tuple = tuple(float(v) for v in x0)
        self.step_index = 0
        self.clamp_count = 0

    @property
    def stamp_ns(self) -> int:
        """Simulation time of ``state`` [ns], exact (an integer count of periods)."""
        return self.step_index * self.period_ns

    def apply_limits(self, tension: float) -> tuple[float, bool]:
        return self.config.limits.clamp(tension)

    def step(self, tension: float) -> StepReport:
        """Hold T (clamped to the actuator band) for one control period."""
        applied, clamped = self.apply_limits(tension)
        self.state = self.integrator.step(self.state, applied)
        self.step_index += 1
        self.clamp_count += clamped
        return StepReport(tension, applied, clamped)
