"""The laws beyond the paper (rupp, scheduled) and the law bank and batch runs that roa,
tune and campaign run them with."""
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tether_controller.law import LawBank, derive
from tether_controller.params import ControllerConfig, load_controller_config
from tether_hil.analysis.replay.checks import DECAY_RTOL, check_run
from tether_hil.analysis.replay.record import RunRecord
from tether_hil.cli import main
from tether_hil.offline.batch import run_batch
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import (amplitude, fitted_over_predicted, orbits_to,
                                        theta_offset_deg)
from tether_hil.present.trajectory_bag import recorded_parameters
from tether_sim.model import LENGTH
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
DEFAULT = CONFIG / 'default.yaml'
SCHEDULED = CONFIG / 'scheduled.yaml'
LAWS = ('centre_manifold', 'linear', 'rupp', 'scheduled', 'pump')


def config_for(law: str) -> ControllerConfig:
    return load_controller_config(DEFAULT).with_law(law)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


EDGE_OFFSETS = np.array([  # from the equilibrium: where a mirrored operation could slip
    [0.0, 0.0, 3.5, 0.0, 0.0, 0.0],  # theta~ past +pi: wrapped to -2.78
    [0.0, 0.0, -3.5, 1e-4, -50.0, -1.0],  # past -pi
    [0.1, 1e-4, 4.0 * math.pi + 0.3, 0.0, 300.0, 0.5],  # two turns
    [0.05, -2e-4, -7.0, -1e-4, 0.0, 0.0],
    [0.7, 0.0, 0.0, 0.0, 0.0, 0.0],  # 40 deg: between the knee and the fallback
    [0.0, 4.2e-3, 0.0, 0.0, 0.0, 0.0],  # A 104 deg: past the schedule's fallback (n_bar = 0)
    [1.2, 2e-3, 0.3, 1e-3, -8000.0, 10.0],  # 69 deg, every term large
    [0.0, 2.5e-3, 0.0, 0.0, 0.0, 0.0],  # A (62 deg) from omega_phi alone
    [-0.3, -2e-4, 0.0, 0.0, 0.0, 0.0],  # 18 deg: between the knee and the fallback
])


def random_states(n: int, seed: int) -> np.ndarray:
    """States around the equilibrium, out to 30 deg and 8 km, with rates to match, then the
    edge states of ``EDGE_OFFSETS``."""
    eq = load_plant_config(DEFAULT).system.equilibrium_state()
    scale = np.array([0.5, 1.5e-3, 0.5, 1.5e-3, 8000.0, 10.0])
    states = eq + np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 6)) * scale
    states[:5] = eq  # A^2 = 0: the schedule's n_bar_max branch without a division
    return np.vstack([states, eq + EDGE_OFFSETS])


@pytest.mark.parametrize('law_name', LAWS)
def test_law_bank_equals_the_scalar_law_bit_for_bit(law_name):
    law = derive(config_for(law_name))
    x = random_states(4000, 3)
    bank = law.tension_array(tuple(x.T))
    scalar = np.array([law.tension(tuple(s)) for s in x])
    assert np.array_equal(bank, scalar)
    t, clamped = law.command_array(tuple(x.T))
    assert np.array_equal(t, [law.command(tuple(s))[0] for s in x])
    assert np.array_equal(clamped, [law.command(tuple(s))[1] for s in x])
    assert clamped.any() and not clamped.all()  # both branches of the clamp exercised


def test_mixed_bank_routes_each_row_to_its_law():
    laws = [derive(config_for(name)) for name in LAWS]
    x = random_states(1000, 4)
    which = np.arange(x.shape[0]) % len(laws)
    t = LawBank(laws, which).tension(tuple(x.T))
    assert np.array_equal(t, [laws[w].tension(tuple(s)) for w, s in zip(which, x)])


def test_scheduled_n_bar_follows_the_amplitude():
    law = derive(config_for('scheduled'))
    s = law.schedule
    summary = law.summary()
    knee = math.radians(summary['schedule_knee_amplitude_deg'])
    fallback = math.radians(summary['schedule_fallback_amplitude_deg'])
    assert s.n_bar(0.0) == s.n_bar((0.9 * knee) ** 2) == law.n_bar == s.sign * s.n_bar_max
    for a in np.linspace(1.05 * knee, 0.95 * fallback, 25):
        n = s.n_bar(a * a)
        assert 0.0 < abs(n) < s.n_bar_max
        pull, slack = s.swing(n, a)  # the bound is active on one side, kept on both
        limits = s.swing_limits
        assert pull <= limits[0] * (1 + 1e-9) and slack <= limits[1] * (1 + 1e-9)
        assert max(pull / limits[0], slack / limits[1]) == pytest.approx(1.0, rel=1e-9)
    assert s.n_bar((1.05 * fallback) ** 2) == 0.0
    a2 = np.geomspace(1e-8, 1.0, 500)
    assert np.array_equal(s.n_bar_array(a2), [s.n_bar(v) for v in a2])


@pytest.mark.parametrize('law_name', LAWS)
def test_batch_run_follows_the_scalar_simulator(law_name):
    plant = load_plant_config(DEFAULT)
    law = derive(config_for(law_name))
    offsets = np.array([[0.17, 0.0, 0.02, 1e-5, 100.0, 0.1],
                        [0.05, 1e-4, 0.0, 0.0, 0.0, 0.0],
                        [0.6, 0.0, -0.2, 0.0, -800.0, 0.0]])
    steps = 300
    batch = run_batch(plant, LawBank([law], np.zeros(3, dtype=np.intp)), offsets, steps,
                      sample_every=1, tail_steps=50)
    scale = np.array([1.0, 1e-3, 1.0, 1e-3, 2e4, 20.0])
    for i, offset in enumerate(offsets):
        traj = simulate(dataclasses.replace(plant, initial_offset=tuple(offset)), law, steps)
        assert batch.failed_at[i] == -1
        # numpy's sin and cos may differ from libm's in the last bit: not bit for bit
        assert np.max(np.abs(batch.final[i] - traj.states[-1]) / scale) < 1e-12
        assert np.allclose(batch.amplitude[i], amplitude(traj.states, law.a1),
                           rtol=1e-12, atol=0.0)
        assert batch.clamped_steps[i] == traj.clamped.sum()
        assert batch.tension_min[i] == pytest.approx(-traj.applied.max(), rel=1e-12)
        assert batch.tension_max[i] == pytest.approx(-traj.applied.min(), rel=1e-12)
        tail = traj.states[-50:]
        assert batch.tail_length_max[i] == pytest.approx(
            np.max(np.abs(tail[:, LENGTH] - plant.system.nominal_length)), rel=1e-9)


def test_batch_stops_a_failing_trajectory_alone():
    plant = load_plant_config(DEFAULT)
    law = derive(config_for('linear'))
    offsets = np.zeros((2, 6))
    offsets[0, 0] = math.radians(84.9)  # tumbles through the 85 deg singular limit
    offsets[0, 1] = 5e-3
    offsets[1, 0] = 0.1
    batch = run_batch(plant, LawBank([law], np.zeros(2, dtype=np.intp)), offsets, 200)
    assert batch.failed_at[0] >= 0 and batch.failure[0] == 1  # 'singular phi'
    assert batch.failed_at[1] == -1 and np.isfinite(batch.amplitude[1]).all()


def test_scheduled_meets_the_issue_targets_on_the_full_model():
    """Default case, phi from 10 deg: below 1 deg in under 5 orbits, 5..100 N, theta < 10 deg,
    and the amplitude runs down as the schedule's averaged dynamics predict."""
    plant = load_plant_config(SCHEDULED)
    law = derive(load_controller_config(SCHEDULED))
    traj = simulate(plant, law, steps_for_orbits(plant, 5.0))
    orbits = traj.stamps_ns / 1e9 / plant.system.orbit_period
    reached = orbits_to(amplitude(traj.states, law.a1), orbits, math.radians(1.0))
    assert reached is not None and reached < 5.0
    assert not traj.clamped.any()
    assert 5.0 <= (-traj.applied).min() and (-traj.applied).max() <= 100.0
    assert np.max(np.abs(theta_offset_deg(traj.states, plant))) < 10.0
    ratio = fitted_over_predicted(traj.stamps_ns, traj.states, law)
    assert ratio == pytest.approx(1.0, abs=DECAY_RTOL)


def record_of(path: Path, orbits: float, law=None) -> RunRecord:
    """A simulated run as the replay checks see a bag of it."""
    plant = load_plant_config(path)
    law = derive(load_controller_config(path)) if law is None else law
    traj = simulate(plant, law, steps_for_orbits(plant, orbits))
    return RunRecord(recorded_parameters(path), traj.stamps_ns, traj.states,
                     np.concatenate([[0.0], traj.applied]), traj.stamps_ns[:-1],
                     traj.commanded, law_record=json.loads(json.dumps(law.summary())))


def test_replay_checks_pass_for_scheduled_and_check_its_decay():
    findings = {f.check: f for f in check_run(record_of(SCHEDULED, 3.0))}
    assert all(f.ok for f in findings.values()), [f.line() for f in findings.values()]
    assert 'bit for bit' in findings['controller replay'].detail
    assert 'scheduled prediction' in findings['decay'].detail


def test_replay_decay_check_fails_a_scheduled_run_that_decays_too_slowly():
    # the run flies schedule_fraction 0.4 (half the swing, so about half the rate); the
    # parameters and their law record claim 0.8: the commands differ from the record's law
    # and the decay misses the prediction
    slow = derive(load_controller_config(SCHEDULED).with_law('scheduled',
                                                             schedule_fraction=0.4))
    run = record_of(SCHEDULED, 3.0, slow)
    claimed = json.loads(json.dumps(derive(load_controller_config(SCHEDULED)).summary()))
    findings = {f.check: f for f in check_run(dataclasses.replace(run, law_record=claimed))}
    assert not findings['controller replay'].ok
    assert not findings['decay'].ok and 'scheduled prediction' in findings['decay'].detail
    # with the slow law's own record the commands replay from it, and the record is
    # refused against the parameters
    findings = {f.check: f for f in check_run(run)}
    assert findings['controller replay'].ok
    assert not findings['law record'].ok and 'schedule_fraction' in findings['law record'].detail


def test_replay_checks_pass_for_rupp_without_a_decay_claim(tmp_path):
    path = tmp_path / 'rupp.yaml'
    path.write_text(DEFAULT.read_text().replace(
        'law: centre_manifold', 'law: rupp\n    rupp_a: 6.0\n    rupp_b: 4.0').replace(
        '    closed_loop_poles: [-1.0, -1.5, -2.0, -2.5]   # A^- poles [Omega]\n', '').replace(
        '    decay_per_orbit: 40.0', ''))
    findings = {f.check: f for f in check_run(record_of(path, 2.0))}
    assert all(f.ok for f in findings.values()), [f.line() for f in findings.values()]
    assert 'bit for bit' in findings['controller replay'].detail
    assert findings['decay'].detail.startswith('not checked for the rupp law')


@pytest.mark.parametrize('law, changes, message', [
    ('rupp', {'rupp_a': 2.0}, 'law rupp with rupp_a = 2, rupp_b = 4'),
    ('rupp', {'rupp_b': -1.0}, 'not Hurwitz'),
    ('rupp', {'rupp_a': math.nan}, 'rupp_a = nan: must be a finite number'),
    ('rupp', {'n_bar': 1e5}, "n_bar = 100000.0: not used by law 'rupp'"),
    ('rupp', {'closed_loop_poles': (-1.0, -2.0, -3.0, -4.0)},
     "closed_loop_poles = [-1.0, -2.0, -3.0, -4.0]: not used by law 'rupp'"),
    ('rupp', {'m_bar': 1.0}, "m_bar = 1.0: must be 0 for law 'rupp'"),
    ('scheduled', {'schedule_fraction': 0.0}, 'schedule_fraction = 0.0: must be in (0, 1]'),
    ('scheduled', {'schedule_fraction': 1.5}, 'schedule_fraction = 1.5: must be in (0, 1]'),
    ('scheduled', {'n_bar_max': -1.0}, 'n_bar_max = -1.0: must be > 0'),
    ('scheduled', {'decay_per_orbit': 40.0},
     "decay_per_orbit = 40.0: not used by law 'scheduled'"),
    ('scheduled', {'n_bar': 1e5}, "n_bar = 100000.0: not used by law 'scheduled'"),
    ('centre_manifold', {'rupp_a': 6.0}, "rupp_a = 6.0: not used by law 'centre_manifold'"),
    ('linear', {'schedule_fraction': 0.5},
     "schedule_fraction = 0.5: not used by law 'linear'"),
])
def test_bad_rupp_and_scheduled_configs_are_refused(law, changes, message):
    with pytest.raises(ValueError) as err:
        derive(dataclasses.replace(config_for(law), **changes))
    assert message in str(err.value)


def test_scheduled_band_without_room_is_refused():
    base = config_for('scheduled')
    nominal = base.system.nominal_tension_magnitude()
    limits = dataclasses.replace(base.limits, tension_max=nominal)
    with pytest.raises(ValueError, match='leaves no room to pull beyond the nominal'):
        derive(dataclasses.replace(base, limits=limits))


def test_refused_law_exits_2_from_the_cli(tmp_path, capsys):
    path = tmp_path / 'bad.yaml'
    path.write_text(SCHEDULED.read_text().replace('schedule_fraction: 0.8',
                                                  'schedule_fraction: 2.0'))
    for argv in (('law',), ('tune', '--max-offset-deg', 5),
                 ('compare', '--orbits', 1, '-o', tmp_path / 'c.png'),
                 ('roa', '--samples', 2, '-o', tmp_path / 'r.png')):
        code, _, err = run(capsys, *argv, '--params-file', path)
        assert code == 2, argv
        assert err.startswith('tether-hil: error: schedule_fraction = 2.0: must be in (0, 1]')
    code, _, err = run(capsys, 'tune', '--params-file', DEFAULT, '--max-offset-deg', 90)
    assert code == 2 and 'max_offset_deg = 90.0: must be in (0, 85)' in err
