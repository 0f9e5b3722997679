"""The centre-manifold law: invariance, predicted decay, refusals (no rclpy)."""
import dataclasses
import math

import numpy as np
import pytest

from tether_controller.law import MONOMIALS, XI, derive
from tether_controller.params import ControllerConfig
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import summarize
from tether_rig.errors import ConfigError
from tether_sim.model import OMEGA_PHI, PHI, TetherSystem, rhs
from tether_sim.params import PlantConfig, TensionLimits

MU = 3.986004418e14
R0 = 6_678_137.0


def case(equilibrium='outward', length=20_000.0, **controller):
    system = TetherSystem(R0, MU, 500.0, length, equilibrium)
    limits = TensionLimits(0.0, 1000.0)
    return system, limits, ControllerConfig(system=system, limits=limits, **controller)


def manifold(law, z):
    x, y = z
    return law.eta @ np.array([x * x, x * y, y * y])


def invariance_residual(law, z):
    """d(pi(z))/dt - xi' on the manifold, under the full nonlinear closed loop."""
    system = law.system
    X = np.zeros(6)
    X[[PHI, OMEGA_PHI]] = z
    X[list(XI)] = manifold(law, z)
    x = system.equilibrium_state() + X
    f = np.array(rhs(tuple(x), law.tension(x) / system.subsatellite_mass,
                     system.orbit_radius, system.orbit_rate))
    zx, zy = z
    dz = f[[PHI, OMEGA_PHI]]
    grad = law.eta @ np.array([[2 * zx, 0.0], [zy, zx], [0.0, 2 * zy]])  # d pi / dz
    return grad @ dz - f[list(XI)]


CONFIGS = {
    'outward default': dict(decay_per_orbit=40.0),
    'outward m_bar p_bar': dict(closed_loop_poles=(-0.8, -1.2, -1.6, -3.0), m_bar=50.0,
                                p_bar=2.0e6, decay_per_orbit=25.0),
    'inward': dict(equilibrium='inward', closed_loop_poles=(-1.0, -1.3, -1.7, -2.0),
                   m_bar=-20.0, p_bar=-1.0e6, decay_per_orbit=30.0),
    'inward 50 km, n_bar given': dict(equilibrium='inward', length=50_000.0, n_bar=2.0e5),
    'linear law': dict(law='linear'),
}


@pytest.mark.parametrize('name', CONFIGS)
def test_manifold_is_invariant_to_second_order(name):
    opts = dict(CONFIGS[name])
    _, _, config = case(opts.pop('equilibrium', 'outward'), opts.pop('length', 20_000.0),
                        **opts)
    law = derive(config)
    direction = np.array([1.0, 0.6 * law.a1])
    eps = [1e-2, 5e-3, 2.5e-3, 1.25e-3]
    res = [np.linalg.norm(invariance_residual(law, e * direction)) for e in eps]
    # Second-order invariance: the residual is O(|z|^3) or smaller. It is in fact O(|z|^4):
    # xi' is even in z (the phi -> -phi symmetry), so the manifold has no cubic terms and
    # each halving of |z| divides the residual by ~16.
    orders = [math.log2(a / b) for a, b in zip(res, res[1:])]
    assert all(3.8 < p < 4.2 for p in orders), (res, orders)
    # ...while a manifold wrong at second order leaves an O(|z|^2) residual.
    wrong = dataclasses.replace(law, eta=law.eta * 1.1)
    bad = [np.linalg.norm(invariance_residual(wrong, e * direction)) for e in (1e-3, 5e-4)]
    assert 3.5 < bad[0] / bad[1] < 4.5


DECAY_CASES = {
    # name: (equilibrium, l*, controller options, orbits)
    'outward default': ('outward', 20_000.0, dict(decay_per_orbit=40.0), 40),
    'outward poles m_bar p_bar': ('outward', 20_000.0,
                                  dict(closed_loop_poles=(-0.8, -1.2, -1.6, -3.0),
                                       m_bar=50.0, p_bar=2.0e6, decay_per_orbit=25.0), 40),
    'inward n_bar given': ('inward', 20_000.0,
                           dict(closed_loop_poles=(-1.0, -1.3, -1.7, -2.0), m_bar=-20.0,
                                p_bar=-1.0e6, n_bar=1.5e5), 40),
    'inward 50 km': ('inward', 50_000.0, dict(decay_per_orbit=30.0), 40),
}


@pytest.mark.parametrize('name', DECAY_CASES)
def test_simulated_decay_matches_prediction(name):
    equilibrium, length, opts, orbits = DECAY_CASES[name]
    system, limits, config = case(equilibrium, length, **opts)
    law = derive(config)
    plant = PlantConfig(system=system, limits=limits, control_period=5.0,
                        initial_offset=(math.radians(8.0), 0.0, 0.0, 0.0, 0.0, 0.0))
    summary = summarize(simulate(plant, law, steps_for_orbits(plant, orbits)), law)
    assert summary['predicted_decay_per_orbit'] > 0.0
    assert summary['fitted_decay_per_orbit'] == pytest.approx(
        summary['predicted_decay_per_orbit'], rel=0.05)
    assert summary['final_amplitude_deg'] < 0.5 * summary['initial_amplitude_deg']


def test_decay_target_solves_n_bar_and_lambda_is_affine_in_it():
    _, _, config = case(decay_per_orbit=40.0)
    law = derive(config)
    assert law.predicted_decay_per_orbit == pytest.approx(40.0, rel=1e-9)
    again = derive(dataclasses.replace(config, decay_per_orbit=None, n_bar=law.n_bar))
    assert again.lam == pytest.approx(law.lam, rel=1e-9)
    half = derive(dataclasses.replace(config, decay_per_orbit=None, n_bar=law.n_bar / 2))
    assert half.predicted_decay_per_orbit == pytest.approx(20.0, rel=1e-6)


def test_lambda_depends_on_n_bar_only():
    base = derive(case(n_bar=1e5)[2])
    other = derive(case(n_bar=1e5, m_bar=300.0, p_bar=5e6)[2])
    assert other.lam == pytest.approx(base.lam, rel=1e-9)
    assert other.quadratic != pytest.approx(base.quadratic)


def test_manifold_columns_and_free_parameters():
    law = derive(case(m_bar=7.0, n_bar=3e4, p_bar=11.0)[2])
    assert MONOMIALS == ('phi^2', 'phi*omega_phi', 'omega_phi^2')
    assert law.eta[0, 1] == pytest.approx(7.0)
    assert law.eta[0, 2] == pytest.approx(3e4)
    assert law.eta[2, 2] == pytest.approx(11.0)
    # eq. (24), right as printed: eta_1^20 = -a1^2 n_bar, eta_2^02 = m_bar.
    assert law.eta[0, 0] == pytest.approx(-law.a1 ** 2 * 3e4, rel=1e-9)
    assert law.eta[1, 2] == pytest.approx(7.0, rel=1e-9)


def test_linear_law_has_no_quadratic_feedback_and_slow_decay():
    law = derive(case(law='linear')[2])
    assert law.quadratic == (0.0, 0.0, 0.0)
    centre = derive(case(decay_per_orbit=40.0)[2])
    assert 0.0 < law.predicted_decay_per_orbit < 0.01 * centre.predicted_decay_per_orbit


def test_poles_are_placed():
    law = derive(case(closed_loop_poles=(-0.5, -1.0, -2.0, -4.0), n_bar=1e5)[2])
    placed = np.sort(law.eigenvalues.real / law.system.orbit_rate)
    assert placed == pytest.approx([-4.0, -2.0, -1.0, -0.5], rel=1e-8)
    assert np.all(np.abs(law.eigenvalues.imag) < 1e-12)
    assert all(v > 0 for v in law.routh.values())


REFUSALS = {
    'negative K4': (dict(gains=(0.02, -95.0, 7e-6, -0.008), n_bar=1e5), 'not Hurwitz'),
    'zero gains': (dict(gains=(0.0, 0.0, 0.0, 0.0), n_bar=1e5), 'not Hurwitz'),
    'wrong sign n_bar': (dict(n_bar=-1e5), 'needs n_bar >'),
}


@pytest.mark.parametrize('name', REFUSALS)
def test_refused_laws_name_the_failed_condition(name):
    opts, message = REFUSALS[name]
    with pytest.raises(ValueError, match=message):
        derive(case(**opts)[2])


CONFIG_ERRORS = {
    'both gains and poles': (dict(gains=(1.0, 1.0, 1.0, 1.0),
                                  closed_loop_poles=(-1.0, -1.0, -1.0, -1.0)), 'both set'),
    'positive pole': (dict(closed_loop_poles=(-1.0, -1.0, 0.5, -1.0)),
                      r'closed_loop_poles\[2\] = 0.5: must be < 0'),
    'three poles': (dict(closed_loop_poles=(-1.0, -1.0, -1.0)), 'needs 4 values'),
    'n_bar and decay': (dict(n_bar=1.0, decay_per_orbit=3.0), 'both set'),
    'negative decay': (dict(decay_per_orbit=-3.0), 'must be > 0'),
    'unknown law': (dict(law='pid'), "law = 'pid'"),
    'nan m_bar': (dict(m_bar=math.nan), 'm_bar = nan'),
}


@pytest.mark.parametrize('name', CONFIG_ERRORS)
def test_bad_controller_configs_are_refused(name):
    opts, message = CONFIG_ERRORS[name]
    with pytest.raises(ValueError, match=message):
        case(**opts)


def test_tension_limits_must_hold_the_nominal_tension():
    system = TetherSystem(R0, MU, 500.0, 20_000.0)
    with pytest.raises(ValueError, match='cannot hold the nominal tension 40.03'):
        ControllerConfig(system=system, limits=TensionLimits(50.0, 100.0))


def test_command_is_clamped_and_finite():
    system = TetherSystem(R0, MU, 500.0, 20_000.0)
    law = derive(ControllerConfig(system=system, limits=TensionLimits(30.0, 50.0)))
    x = system.equilibrium_state()
    x[PHI] = math.radians(20.0)
    assert law.tension(x) < -50.0
    assert law.command(x) == (-50.0, True)
    x[PHI] = math.nan
    with pytest.raises(ValueError, match='not finite'):
        law.command(x)


def test_a_non_finite_coefficient_is_refused_by_name():
    law = derive(case()[2])
    assert law.coefficients.k1 == law.gains[0] and law.coefficients.u02 == law.quadratic[2]
    with pytest.raises(RuntimeError, match='non-finite coefficient: u11 = nan'):
        dataclasses.replace(law.coefficients, u11=math.nan)


def test_refusals_are_the_projects_config_error():
    """The tools map only the project's errors to exit 2 (ConfigError is a ValueError)."""
    for opts, message in REFUSALS.values():
        with pytest.raises(ConfigError, match=message):
            derive(case(**opts)[2])
