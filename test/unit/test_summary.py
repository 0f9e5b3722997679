"""The summary of a run (``tether_hil.offline.metrics.summarize``, shared by simulate, run and bag
info): orbits to 1 deg and the in-plane maxima, on synthetic trajectories whose answers are
known (no rclpy)."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.cli import main
from tether_hil.analysis.bound import bound_orbits, ratio_keys
from tether_hil.offline.metrics import SCHEDULED_KEYS, orbits_to, summarize
from tether_hil.offline.trajectory import Trajectory
from tether_sim.model import LENGTH, LENGTH_RATE, OMEGA_PHI, PHI, THETA
from tether_rig.errors import ConfigError
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
NEW_KEYS = ('orbits_to_1deg', 'theta_max_deg', 'length_offset_max',
            'length_offset_max_fraction', 'length_rate_max')


def synthetic(path: Path, phi_deg, theta_offset=0.0, length_offset=0.0, length_rate=0.0,
              omega_phi=0.0) -> tuple[Trajectory, object, np.ndarray]:
    """A trajectory with the given phi samples [deg] (omega_phi, in-plane offsets per sample
    or constant) on the equilibrium of ``path``'s system, 5 s apart; (traj, law, orbits)."""
    law = derive(load_controller_config(path))
    system = load_plant_config(path).system
    n = len(phi_deg)
    states = np.tile(system.equilibrium_state(), (n, 1))
    states[:, PHI] = np.radians(phi_deg)
    states[:, OMEGA_PHI] = omega_phi
    states[:, THETA] += theta_offset
    states[:, LENGTH] += length_offset
    states[:, LENGTH_RATE] = length_rate
    stamps = np.arange(n, dtype=np.int64) * 5_000_000_000
    tension = np.full(n - 1, law.nominal_tension())
    traj = Trajectory(stamps, states, tension, tension, np.zeros(n - 1, dtype=bool))
    return traj, law, stamps / 1e9 / system.orbit_period


DECAYING = [10.0, 6.0, 3.0, 1.5, 0.9, 0.6, 0.4, 0.3]
ORBITS_TO_1DEG = {  # phi samples [deg] -> index of the sample from which A <= 1 deg, or None
    'decays and stays below': (DECAYING, 4),
    'never reaches': ([10.0, 8.0, 6.0, 4.0, 2.0, 1.5, 1.2, 1.01], None),
    'dips below and comes back up': ([10.0, 3.0, 0.8, 0.5, 0.9, 1.3, 2.0, 2.5], None),
    'dips, comes back, settles': ([10.0, 0.8, 0.5, 1.3, 1.1, 0.7, 0.5, 0.3], 5),
    'below from the start': ([0.9, 0.5, 0.4, 0.3, 0.2, 0.2, 0.1, 0.1], 0),
    'exactly 1 deg counts as reached': ([10.0, 5.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0], 3),
    'above at the last sample only': ([10.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.2], None),
}


@pytest.mark.parametrize('name', ORBITS_TO_1DEG)
def test_orbits_to_1deg(name):
    phi, index = ORBITS_TO_1DEG[name]
    traj, law, orbits = synthetic(CONFIG / 'default.yaml', phi)
    got = summarize(traj, law)['orbits_to_1deg']
    assert got == (None if index is None else pytest.approx(orbits[index], rel=1e-12))
    assert orbits_to(np.radians(phi), orbits, math.radians(1.0)) == got


def test_orbits_to_1deg_counts_the_amplitude_not_phi_alone():
    # phi = 0.5 deg throughout, but omega_phi carries A above 1 deg until the last 2 samples
    law = derive(load_controller_config(CONFIG / 'default.yaml'))
    rate = np.array([2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 0.0, 0.0]) * math.radians(1.0) * law.a1
    traj, law, orbits = synthetic(CONFIG / 'default.yaml', [0.5] * 8, omega_phi=rate)
    assert summarize(traj, law)['orbits_to_1deg'] == pytest.approx(orbits[6], rel=1e-12)


IN_PLANE = {  # (params file, theta~ [rad], l~ [m], v [m/s]) -> the maxima
    'outward, wrapped theta~': ('default.yaml', [0.0, 0.02, 2 * math.pi - 0.05, -0.01],
                                [0.0, 150.0, -400.0, 10.0], [0.0, -2.5, 1.0, 0.5],
                                (math.degrees(0.05), 400.0, 400.0 / 20_000.0, 2.5)),
    'inward (theta_eq = pi)': ('cases/inward.yaml', [0.1, -0.2, 0.0, 0.0],
                               [-1000.0, 0.0, 0.0, 300.0], [0.0, 0.0, 4.0, -3.0],
                               (math.degrees(0.2), 1000.0, 1000.0 / 20_000.0, 4.0)),
    'long tether: fraction of its l*': ('cases/long_tether.yaml', [0.0, 0.0, 0.0, 0.0],
                                        [0.0, 2500.0, 0.0, 0.0], [0.0] * 4,
                                        (0.0, 2500.0, 2500.0 / 50_000.0, 0.0)),
}


@pytest.mark.parametrize('name', IN_PLANE)
def test_in_plane_maxima(name):
    path, theta, length, rate, expected = IN_PLANE[name]
    traj, law, _ = synthetic(CONFIG / path, [10.0, 8.0, 6.0, 4.0], np.array(theta),
                             np.array(length), np.array(rate))
    s = summarize(traj, law)
    got = tuple(s[k] for k in NEW_KEYS[1:])
    assert got == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_scheduled_summary_keeps_its_renamed_keys_and_gains_the_new_ones():
    traj, law, _ = synthetic(CONFIG / 'scheduled.yaml', DECAYING)
    s = summarize(traj, law)
    assert set(SCHEDULED_KEYS.values()) <= set(s) and not set(SCHEDULED_KEYS) & set(s)
    assert set(NEW_KEYS) <= set(s)


def test_simulate_prints_the_new_keys_as_json_and_text(capsys):
    argv = ['simulate', '--params-file', str(CONFIG / 'scheduled.yaml'), '--orbits', '3']
    assert main(argv + ['--json']) == 0
    s = json.loads(capsys.readouterr().out)
    assert 0.0 < s['orbits_to_1deg'] < 3.0  # the scheduled law reaches 1 deg in ~1.9 orbits
    assert 0.0 < s['theta_max_deg'] < 10.0
    assert s['length_offset_max_fraction'] == pytest.approx(s['length_offset_max'] / 20_000.0)
    assert s['length_rate_max'] > 0.0
    assert main(argv) == 0
    text = dict(line.split(None, 1) for line in capsys.readouterr().out.splitlines()[1:])
    assert float(text['orbits_to_1deg']) == pytest.approx(s['orbits_to_1deg'], rel=1e-5)
    assert set(NEW_KEYS) <= set(text)
    assert main(['simulate', '--params-file', str(CONFIG / 'linear.yaml'), '--orbits', '1',
                 '--json']) == 0
    assert json.loads(capsys.readouterr().out)['orbits_to_1deg'] is None


# issue 26, item 3: orbits_to_target (the optimum's terminal box held to the end) and the
# ratio to the bound given with --optimal
BOUND = 0.932  # the default case's time-optimal orbits (README, Time-optimal bound)


def test_orbits_to_target_waits_for_the_in_plane_box():
    """A falls below 1 deg at sample 4, but l~ leaves the box (2 % of l*) until sample 6."""
    traj, law, orbits = synthetic(CONFIG / 'default.yaml', [10, 6, 3, 1.5, 0.9, 0.6, 0.4, 0.3],
                                  length_offset=np.array([0, 0, 0, 0, 900, 500, 100, 0.0]))
    s = summarize(traj, law)
    assert s['orbits_to_1deg'] == pytest.approx(orbits[4])
    assert s['orbits_to_target'] == pytest.approx(orbits[6])


def test_orbits_to_target_is_none_when_the_run_ends_outside_the_box():
    traj, law, _ = synthetic(CONFIG / 'default.yaml', [10, 3, 0.5, 0.5],
                             length_offset=np.array([0, 0, 0, 500.0]))
    assert summarize(traj, law)['orbits_to_target'] is None
    assert ratio_keys({'orbits_to_target': None}, BOUND) == {
        'optimal_orbits': BOUND, 'ratio_to_optimal': None}


def test_simulate_json_gives_orbits_to_target_and_the_ratio(capsys):
    """Law pump on the default case: in the box from 1.394 orbits (README, law pump)."""
    assert main(['simulate', '--params-file', str(CONFIG / 'pump.yaml'), '--orbits', '2',
                 '--json', '--optimal', str(BOUND)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s['orbits_to_target'] == pytest.approx(1.394, abs=5e-4)
    assert s['orbits_to_1deg'] < s['orbits_to_target']
    assert s['ratio_to_optimal'] == pytest.approx(s['orbits_to_target'] / BOUND)
    assert s['optimal_orbits'] == BOUND


@pytest.mark.parametrize('text, message', [
    ('0', 'must be a finite number of orbits > 0'),
    ('-1', 'must be a finite number of orbits > 0'),
    ('inf', 'must be a finite number of orbits > 0'),
    ('/nonexistent/optimum', 'must be a number of orbits > 0 or the bag folder'),
])
def test_a_bad_bound_is_refused(text, message):
    with pytest.raises(ConfigError, match=message):
        bound_orbits(text)


def test_a_bag_without_an_optimum_is_refused():
    with pytest.raises(ConfigError, match='holds no optimum'):
        bound_orbits(str(Path(__file__).resolve().parents[2] / 'bags' / 'linear'))
