"""Law scheduled bounds the tension it commands on the centre manifold (issue 14, item 3):
eq. (7) plus m u~ with xi = eta z^2, checked on a phase grid against the closed form."""
import math
from pathlib import Path

import numpy as np
import pytest

from tether_controller.law import XI, derive, expand, solve_manifold
from tether_controller.params import load_controller_config
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import amplitude, orbits_to
from tether_sim.model import OMEGA_PHI, PHI
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
CASES = ('scheduled.yaml', 'cases/inward.yaml', 'cases/high_orbit.yaml',
         'cases/long_tether.yaml')
PHASES = 7200  # grid over one libration: the closed form's extremes to ~1e-7 relative


def scheduled_law(path: str):
    config = load_controller_config(CONFIG / path)
    return derive(config if config.law == 'scheduled' else config.with_law('scheduled'))


def manifold_tension_range(law, a: float) -> tuple[float, float]:
    """(max, min) of -T - T* over a libration of amplitude ``a`` [rad] on the manifold,
    evaluated with the law itself on a phase grid."""
    s = law.schedule
    n = s.n_bar(a * a)
    config = law.config
    exp = expand(config.system)
    eta, _ = solve_manifold(exp, law.a_minus, 'scheduled', (config.m_bar, n, config.p_bar))
    phase = np.linspace(0.0, 2.0 * math.pi, PHASES, endpoint=False)
    phi, wphi = a * np.cos(phase), -law.a1 * a * np.sin(phase)
    xi = eta @ np.array([phi * phi, phi * wphi, wphi * wphi])  # rows: XI
    x = np.tile(config.system.equilibrium_state(), (PHASES, 1))
    x[:, PHI], x[:, OMEGA_PHI] = phi, wphi
    x[:, list(XI)] += xi.T
    swing = -law.tension_array(tuple(x.T)) + law.nominal_tension()
    return float(swing.max()), float(swing.min())


@pytest.mark.parametrize('path', CASES)
def test_the_bound_is_on_the_commanded_tension_on_the_manifold(path):
    law = scheduled_law(path)
    s = law.schedule
    summary = law.summary()
    knee = math.radians(summary['schedule_knee_amplitude_deg'])
    pull_limit, slack_limit = s.swing_limits
    for a in np.geomspace(0.5 * knee, math.radians(40.0), 9):
        pull, slack = manifold_tension_range(law, a)
        closed = s.swing(s.n_bar(a * a), a)
        assert pull == pytest.approx(closed[0], rel=1e-6)
        assert -slack == pytest.approx(closed[1], rel=1e-6, abs=1e-9 * slack_limit)
        assert pull <= pull_limit * (1 + 1e-9) and -slack <= slack_limit * (1 + 1e-9)
        if a > knee:  # the bound is active on one side
            assert max(pull / pull_limit, -slack / slack_limit) == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize('path', CASES)
def test_the_fallback_lies_beyond_the_old_u_only_bound(path):
    """Bounding u~ alone (the old schedule) stopped damping near 30 deg; the full term,
    which the in-plane feedback partly cancels, keeps n_bar > 0 out to 70 deg and more."""
    law = scheduled_law(path)
    assert law.summary()['schedule_fallback_amplitude_deg'] > 70.0
    assert law.schedule.n_bar(math.radians(60.0) ** 2) != 0.0


def test_scheduled_default_case_reaches_1deg_in_under_2_orbits_inside_the_band():
    law = scheduled_law('scheduled.yaml')
    plant = load_plant_config(CONFIG / 'scheduled.yaml')
    traj = simulate(plant, law, steps_for_orbits(plant, 3.0))
    orbits = traj.stamps_ns / 1e9 / plant.system.orbit_period
    reached = orbits_to(amplitude(traj.states, law.a1), orbits, math.radians(1.0))
    assert reached is not None and reached < 2.0  # 3.64 under the old u~-only bound
    assert not traj.clamped.any()
    tension = -traj.applied
    # the band is used: well beyond the old 25..67 N
    assert tension.min() < 10.0 and tension.max() > 90.0
