"""Fixed-step RK4 with a zero-order hold on the tension over each control period.

Why this method is enough: the fastest motion of the plant near station keeping is the
out-of-plane libration at a1 ~ 2 Omega (1.2e-3 rad/s at 300 km) and the closed-loop
in-plane poles the controller places, a few Omega. With substeps h such that
h * rate_bound <= ``MAX_PHASE_PER_STEP`` (0.05 rad), RK4's local error is of order
(0.05)^5 / 120 ~ 3e-9 of the state per step, so over 100 orbits (~10^5 steps at the
default period) the accumulated error stays near 1e-5 rad of libration phase, four orders
below the centre-manifold law's effect (a 10 deg amplitude falling by degrees over
tens of orbits). The tension is piecewise constant, so each control period is smooth and
RK4 keeps its order; ``test/unit/test_integrator.py`` checks it against DOP853 at
rtol 1e-12.
"""
from __future__ import annotations

import math
from types import ModuleType

from tether_rig.errors import ConfigError, SolverError
from tether_sim.model import STATE_NAMES, TetherSystem, check_state, rhs

MAX_PHASE_PER_STEP = 0.05  # h * rate_bound [rad]
RATE_BOUND_PER_OMEGA = 6.0  # rate_bound = 6 Omega covers a1 ~ 2 Omega and placed poles


class UnphysicalStateError(SolverError):
    """The integration reached a singular or unphysical state."""


def substeps_for(system: TetherSystem, control_period: float) -> int:
    """Number of RK4 steps per control period (see the module docstring)."""
    rate_bound = RATE_BOUND_PER_OMEGA * system.orbit_rate
    return max(1, math.ceil(control_period * rate_bound / MAX_PHASE_PER_STEP))


def rk4_hold(x: tuple, accel, h: float, substeps: int, r0: float, omega: float,
             fn: ModuleType = math) -> tuple:
    """``substeps`` classical RK4 steps of size ``h`` [s] from ``x`` with the tension
    acceleration T/m [m/s^2] held; ``fn`` = math for floats, numpy for arrays of states
    (the same operations, so a batch row follows the scalar run)."""
    hh = 0.5 * h
    s = x
    for _ in range(substeps):
        k1 = rhs(s, accel, r0, omega, fn)
        k2 = rhs(tuple(si + hh * ki for si, ki in zip(s, k1)), accel, r0, omega, fn)
        k3 = rhs(tuple(si + hh * ki for si, ki in zip(s, k2)), accel, r0, omega, fn)
        k4 = rhs(tuple(si + h * ki for si, ki in zip(s, k3)), accel, r0, omega, fn)
        s = tuple(si + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
                  for si, d1, d2, d3, d4 in zip(s, k1, k2, k3, k4))
    return s


class ZohIntegrator:
    """Advance the plant one control period with T held constant."""

    def __init__(self, system: TetherSystem, control_period: float) -> None:
        self.system = system
        self.control_period = float(control_period)
        self.substeps = substeps_for(system, control_period)
        self._h = self.control_period / self.substeps
        self._r0 = system.orbit_radius
        self._omega = system.orbit_rate
        self._inv_mass = 1.0 / system.subsatellite_mass

    def step(self, x: tuple, tension: float) -> tuple:
        """State after one control period from ``x`` under constant tension T [N].

        Raises ``ValueError`` for a bad input and ``UnphysicalStateError`` if the result is
        singular (|phi| near 90 deg), has l <= 0 or is not finite.
        """
        if not math.isfinite(tension):
            raise ConfigError(f'tension = {float(tension)!r} N is not finite')
        check_state(x, 'initial state')
        s = rk4_hold(tuple(float(v) for v in x), tension * self._inv_mass, self._h,
                     self.substeps, self._r0, self._omega)
        try:
            check_state(s, 'integrated state')
        except ValueError as err:
            raise UnphysicalStateError(str(err)) from None
        return s


__all__ = ['STATE_NAMES', 'ZohIntegrator', 'rk4_hold', 'UnphysicalStateError', 'substeps_for']
