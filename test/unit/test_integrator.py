"""Integrator accuracy, conserved quantity, equilibria and failure modes (no rclpy)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tether_sim.integrator import UnphysicalStateError, ZohIntegrator, substeps_for
from tether_sim.model import (EQUILIBRIA, LENGTH, PHI, TetherSystem, derivative,
                              jacobi_integral, rhs)

MU = 3.986004418e14
R0 = 6_678_137.0


def system(equilibrium='outward', length=20_000.0):
    return TetherSystem(R0, MU, 500.0, length, equilibrium)


@pytest.mark.parametrize('equilibrium', EQUILIBRIA)
@pytest.mark.parametrize('length', [1_000.0, 20_000.0, 100_000.0])
def test_equilibria_are_fixed_points(equilibrium, length):
    s = system(equilibrium, length)
    f = derivative(s, s.equilibrium_state(), -s.nominal_tension_magnitude())
    # relative to the size of the individual terms (Omega^2 l* ~ 1e-2 m/s^2)
    assert np.max(np.abs(f)) < 1e-15 * s.orbit_rate ** 2 * R0


def test_inward_tension_differs_from_outward():
    assert system('inward').nominal_tension_magnitude() > \
        system('outward').nominal_tension_magnitude() > 0.0


def dop853(s, x0, tensions, period):
    """Reference: DOP853 at rtol 1e-12 over each held-tension period."""
    x = np.array(x0, dtype=float)
    for tension in tensions:
        def f(_, y, a=tension / s.subsatellite_mass):
            return rhs(tuple(y), a, s.orbit_radius, s.orbit_rate)
        x = solve_ivp(f, (0.0, period), x, method='DOP853', rtol=1e-12, atol=1e-14).y[:, -1]
    return x


def formation(length=20_000.0):
    """T = 0 and the subsatellite on the main satellite's own circular orbit, ahead of it.

    It is an exact equilibrium of the free (untethered) dynamics; nearby motion stays
    bounded for hundreds of orbits, so conservation can be checked over a long run.
    """
    s = system('outward', length)
    alpha = 2.0 * math.asin(length / (2.0 * R0))  # orbital angle between the two
    return s, np.array([0.0, 0.0, 0.5 * math.pi + 0.5 * alpha, 0.0, length, 0.0])


CASES = {
    # name: (equilibrium, offset, tension factors per period (cycled), periods, tolerance)
    # Near station keeping RK4 at h Omega = 0.006 leaves ~1e-10 of each state's scale after
    # 300 periods. The large-angle case tumbles (theta swings past 130 deg, |v| ~ 5 m/s),
    # ~50x faster than the libration, and RK4's h^4 error grows to ~1e-6 there.
    'near equilibrium, nominal T': ('outward', [0.05, 0.0, 0.1, 0.0, 0.0, 0.0], [1.0], 300,
                                    1e-8),
    'large angles, varying T': ('outward', [0.7, 1e-4, 0.5, -1e-4, 0.0, 0.0],
                                [1.0, 1.05, 0.95], 300, 5e-6),
    'inward, reeling': ('inward', [0.3, 0.0, -0.2, 0.0, -500.0, 2.0], [1.2, 0.9], 300, 1e-8),
}


@pytest.mark.parametrize('name', CASES)
def test_rk4_zoh_matches_dop853(name):
    """RK4 with T held over 5 s periods against DOP853 at rtol 1e-12."""
    equilibrium, offset, factors, periods, tolerance = CASES[name]
    s = system(equilibrium)
    tensions = [-factors[k % len(factors)] * s.nominal_tension_magnitude()
                for k in range(periods)]
    integ = ZohIntegrator(s, 5.0)
    x0 = s.equilibrium_state() + np.array(offset)
    x = tuple(x0)
    for tension in tensions:
        x = integ.step(x, tension)
    ref = dop853(s, x0, tensions, 5.0)
    scale = np.array([1.0, s.orbit_rate, 1.0, s.orbit_rate, s.nominal_length,
                      s.nominal_length * s.orbit_rate])
    assert np.max(np.abs((np.array(x) - ref) / scale)) < tolerance


def test_jacobi_integral_drift_over_100_orbits():
    s, x_eq = formation()
    x = tuple(x_eq + np.array([0.01, 1e-6, 1e-4, 0.0, 10.0, 0.0]))
    integ = ZohIntegrator(s, 5.0)
    j0 = jacobi_integral(s, x, 0.0)
    scale = s.orbit_rate ** 2 * s.nominal_length ** 2  # ~540 m^2/s^2
    worst = 0.0
    for k in range(round(100 * s.orbit_period / 5.0)):
        x = integ.step(x, 0.0)
        if k % 50 == 0:
            worst = max(worst, abs(jacobi_integral(s, x, 0.0) - j0))
    # The bound the README states: 1e-9 of Omega^2 l*^2 over 100 orbits at 5 s steps.
    assert worst / scale < 1e-9


def test_jacobi_integral_is_conserved_under_constant_pull():
    """Constant non-zero T over one orbit (the tethered equilibrium is unstable under it)."""
    s = system()
    tension = -s.nominal_tension_magnitude()
    x = tuple(s.equilibrium_state() + np.array([0.1, 0.0, 0.1, 0.0, 0.0, 0.0]))
    integ = ZohIntegrator(s, 5.0)
    j0 = jacobi_integral(s, x, tension)
    for _ in range(round(s.orbit_period / 5.0)):
        x = integ.step(x, tension)
    scale = s.orbit_rate ** 2 * s.nominal_length ** 2
    assert abs(jacobi_integral(s, x, tension) - j0) / scale < 1e-9
    # The check has teeth: the same run with the wrong tension in the integral fails.
    assert abs(jacobi_integral(s, x, 1.0001 * tension) - j0) / scale > 1e-6


def test_substeps_grow_with_the_period():
    s = system()
    assert substeps_for(s, 5.0) == 1
    assert substeps_for(s, 60.0) == math.ceil(60.0 * 6 * s.orbit_rate / 0.05)


BAD_STEPS = {
    'nan tension': ((0.0, 0.0, 0.0, 0.0, 2e4, 0.0), math.nan, ValueError, 'not finite'),
    'inf state': ((math.inf, 0.0, 0.0, 0.0, 2e4, 0.0), -40.0, ValueError, 'phi = inf'),
    'phi at 90 deg': ((math.radians(89.0), 0.0, 0.0, 0.0, 2e4, 0.0), -40.0, ValueError,
                      'singular'),
    'zero length': ((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), -40.0, ValueError, 'length > 0'),
    'short state': ((0.0, 0.0, 0.0), -40.0, ValueError, 'expected 6 values'),
}


@pytest.mark.parametrize('name', BAD_STEPS)
def test_bad_input_raises_clearly(name):
    x, tension, error, message = BAD_STEPS[name]
    with pytest.raises(error, match=message):
        ZohIntegrator(system(), 5.0).step(x, tension)


def test_reaching_a_singular_state_is_a_runtime_error():
    s = system()
    x = s.equilibrium_state()
    x[PHI] = math.radians(84.9)
    x[1] = 0.05  # fast out-of-plane rate: crosses 85 deg within the period
    with pytest.raises(UnphysicalStateError, match='singular'):
        ZohIntegrator(s, 5.0).step(tuple(x), -40.0)
    x = s.equilibrium_state()
    x[LENGTH], x[5] = 1.0, -10.0  # reeling in through l = 0
    with pytest.raises(UnphysicalStateError):
        ZohIntegrator(s, 5.0).step(tuple(x), -40.0)
