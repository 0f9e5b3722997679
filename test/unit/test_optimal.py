"""The time-optimal bound (tether_hil.analysis.optimal): the transcription is the plant's own step,
the settings refuse what cannot be optimised, and a short problem re-simulates to its claim.

The short problem: the default physics with a 20 s hold (272 periods an orbit, 3 RK4
substeps each) from phi = 3 deg to A <= 2 deg, two guesses: a few seconds of IPOPT.
"""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from tether_hil.analysis.optimal import (OptimalSettings, Transcription, check_claim, resimulate,
                                         time_optimal)
from tether_rig.errors import ConfigError
from tether_sim.integrator import rk4_hold
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
SHORT = OptimalSettings(target_deg=2.0, guesses=2, max_orbits=0.4)


def short_plant():
    plant = load_plant_config(CONFIG / 'default.yaml')
    return dataclasses.replace(plant, control_period=20.0,
                               initial_offset=(math.radians(3.0), 0.0, 0.0, 0.0, 0.0, 0.0))


@pytest.fixture(scope='module')
def short():
    return time_optimal(short_plant(), SHORT)


def test_the_transcription_of_one_step_is_rk4_hold():
    plant = short_plant()
    tr = Transcription(plant, SHORT)
    assert tr.substeps == 3  # several substeps, as the plant takes them
    rng = np.random.default_rng(1)
    x0 = plant.system.equilibrium_state()
    states = x0 + rng.uniform(-1.0, 1.0, (20, 6)) * np.array(
        [0.3, 2.0, 0.3, 2.0, 0.3, 0.3]) * tr.scale
    tensions = rng.uniform(-100.0, -5.0, 20)
    numpy_step = np.array(rk4_hold(tuple(states.T), tensions * tr.inv_mass, tr.h, tr.substeps,
                                   plant.system.orbit_radius, plant.system.orbit_rate, np)).T
    for x, t, want in zip(states, tensions, numpy_step):
        got = np.array(tr.step(x, t)).ravel()
        assert np.max(np.abs(got - want) / tr.scale) < 1e-12


@pytest.mark.parametrize('field, value, words', [
    ('target_deg', 0.0, 'target_deg = 0.0: must be a finite number in (0, 90]'),
    ('target_deg', math.nan, 'target_deg = nan'),
    ('objective', 'fast', "objective = 'fast': must be one of time, energy"),
    ('guesses', 0, 'guesses = 0: must be an integer in 1..100'),
    ('theta_max_deg', 0.5, 'theta_max_deg = 0.5: must be a finite number in (1, 90]'),
    ('length_min', 1.0, 'length_min = 1.0'),
    ('length_max', 1.01, 'length_max = 1.01: must be a finite number > 1.02'),
    ('terminal_in_plane', 'yes', "terminal_in_plane = 'yes': must be true or false"),
    ('horizon_orbits', 1.0, 'only the energy objective has a fixed horizon'),
])
def test_settings_refuse_with_the_rule(field, value, words):
    with pytest.raises(ConfigError) as err:
        OptimalSettings(**{field: value})
    assert words in str(err.value)


def test_refuses_a_start_already_at_the_target_and_faults():
    plant = short_plant()
    with pytest.raises(ConfigError, match='already meets the terminal condition'):
        time_optimal(plant, OptimalSettings(target_deg=5.0))
    faulty = dataclasses.replace(plant, faults=dataclasses.replace(
        plant.faults, drop_probability=0.1))
    with pytest.raises(ConfigError, match='injects faults'):
        time_optimal(faulty, SHORT)


def test_the_optimum_resimulates_to_its_own_claim(short):
    assert short.claim_met, short.claim_detail
    assert short.best.feasible and short.best.steps == short.trajectory.commanded.size
    # the plant's re-simulation meets the terminal condition at the horizon the NLP claims
    assert short.reached_step is not None and short.reached_step <= short.steps
    s = short.summary()
    assert s['orbits_to_target'] == pytest.approx(short.steps * 20.0
                                                  / short.plant.system.orbit_period)
    assert s['final_amplitude_deg'] <= 2.0
    assert s['theta_max_deg'] <= 30.0 and 0.5 <= s['length_min_fraction'] \
        <= s['length_max_fraction'] <= 1.5
    assert 5.0 - 1e-9 <= s['tension_min_N'] <= s['tension_max_N'] <= 100.0
    assert not short.trajectory.clamped.any()
    # the search ended on one period short being infeasible
    shorter = [g for g in short.search if g.steps == short.steps - 1]
    assert shorter and not any(g.feasible for g in shorter)


def test_the_spread_over_guesses_is_reported(short):
    s = short.summary()
    assert s['guesses'] == 2 and len(s['spread']) == 2
    assert [g['guess'] for g in s['spread']] == ['guess nominal', 'guess bang-bang 0 deg']
    assert 0 <= s['guesses_converged'] <= 2
    if s['guesses_converged']:
        assert s['guesses_best_terminal_amplitude_deg'] \
            <= s['guesses_worst_terminal_amplitude_deg'] <= 2.0


def test_a_profile_that_misses_the_target_fails_the_claim():
    plant = short_plant()
    tr = Transcription(plant, SHORT)
    traj = resimulate(plant, np.full(100, tr.nominal))  # nominal tension: no damping
    first, met, detail = check_claim(traj, plant, SHORT, tr.a1)
    assert first is None and not met
    assert 'never meets the terminal condition within the 100 periods' in detail


def test_compare_anchors_the_laws_on_the_optimum(short, monkeypatch, tmp_path):
    from tether_controller.params import load_controller_config
    from tether_hil.analysis import compare

    monkeypatch.setattr(compare, 'time_optimal', lambda plant, settings, report: short)
    plant = short.plant
    base = load_controller_config(CONFIG / 'default.yaml')
    runs = compare.compare(plant, {'scheduled': base.with_law('scheduled')}, 3.0)
    runs = compare.with_ratios([compare.optimal_run(plant, 2)] + runs)
    anchor, scheduled = runs[0].row, runs[1].row
    assert anchor['law'] == 'time-optimal' and anchor['ratio_to_optimal'] == 1.0
    assert anchor['orbits_to_target'] == short.orbits_to_target
    # A falls below 1 deg, but scheduled's in-plane motion is not back at station keeping
    # within 3 orbits: no figure to the optimum's target, so no ratio
    assert scheduled['orbits_to_1_deg'] is not None
    assert scheduled['orbits_to_target'] is None and scheduled['ratio_to_optimal'] is None
    reaching = compare.Run('reaching', runs[1].a1, runs[1].trajectory,
                           dict(scheduled, orbits_to_target=2.0 * short.orbits_to_target))
    assert compare.with_ratios([runs[0], reaching])[1].row['ratio_to_optimal'] == 2.0
    assert anchor['theta_max_deg'] == pytest.approx(short.summary()['theta_max_deg'])
    lines = compare.table_lines(runs)
    assert 'x optimal' in lines[0] and lines[2].startswith('time-optimal')
    from tether_hil.present.figures import plot_compare
    path = plot_compare(runs, plant, tmp_path / 'c.png', 'anchor')
    assert path.stat().st_size > 10_000


def test_minimum_energy_at_a_longer_horizon_spends_less_than_the_time_optimum(short):
    settings = OptimalSettings(target_deg=2.0, objective='energy', horizon_orbits=0.4,
                               guesses=1, max_orbits=0.4)
    result = time_optimal(short_plant(), settings)
    assert result.claim_met, result.claim_detail
    assert result.steps == math.ceil(0.4 * short.plant.system.orbit_period / 20.0)
    assert result.steps > short.steps and result.best.energy < short.best.energy
    assert result.summary()['guesses_best_energy'] == result.best.energy


@pytest.mark.parametrize('argv, words', [
    (['--target-deg', '0'], 'target_deg = 0.0: must be a finite number in (0, 90]'),
    (['--tension-min', '50'], 'tension limits [50.0, 100.0] N cannot hold the nominal'),
    (['--horizon', '1'], 'only the energy objective has a fixed horizon'),
    (['--bag', '/nonexistent/b'], '--bag: folder /nonexistent does not exist'),
])
def test_the_verb_refuses_before_any_solve(capsys, monkeypatch, argv, words):
    from tether_hil import cli
    from tether_hil.analysis import optimal

    def no_work(*args, **kwargs):
        raise AssertionError('the solve started')
    monkeypatch.setattr(optimal, 'time_optimal', no_work)
    code = cli.main(['optimal', '--params-file', str(CONFIG / 'default.yaml')] + argv)
    err = capsys.readouterr().err
    assert code == 2 and err.startswith('tether-hil: error: ') and words in err
    assert len(err.splitlines()) == 1
