"""The viable A-only bound (issue 26, item 5): after its first reach the target is held for
``hold_orbits`` inside the path constraints, the tail optimised too, and the re-simulation
by the plant confirms the hold.

The cheap case: the default physics with a 20 s hold from phi = 3 deg to A <= 2 deg without
the in-plane terminal condition (test_optimal.py's short plant), one guess. There the
reach alone ends at l = 1.5 l* still reeling out at 38 m/s: even the band's largest pull
leaves the path constraints at the next period, the ill-posed ending of the issue.
"""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from tether_hil.analysis.optimal import (OptimalSettings, Transcription, at_limit_fraction,
                                         check_claim, profile_record, resimulate,
                                         time_optimal)
from tether_hil.offline.trajectory import Trajectory
from tether_rig.errors import ConfigError
from tether_sim.model import LENGTH, LENGTH_RATE, OMEGA_PHI, PHI, THETA
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'

A_ONLY = OptimalSettings(target_deg=2.0, terminal_in_plane=False, guesses=1, max_orbits=0.3,
                         hold_orbits=0.1)
HOLD_STEPS = 28  # ceil(0.1 orbit / 20 s)


def short_plant():
    """The default case at a 20 s hold from phi = 3 deg."""
    return dataclasses.replace(load_plant_config(CONFIG / 'default.yaml'), control_period=20.0,
                               initial_offset=(math.radians(3.0), 0.0, 0.0, 0.0, 0.0, 0.0))


@pytest.fixture(scope='module')
def viable():
    return time_optimal(short_plant(), A_ONLY)


@pytest.fixture(scope='module')
def reach_only():
    return time_optimal(short_plant(), dataclasses.replace(A_ONLY, hold_orbits=0.0))


def test_the_hold_defaults_to_half_an_orbit_for_the_a_only_problem_only():
    assert OptimalSettings(terminal_in_plane=False).hold == 0.5
    assert OptimalSettings().hold == 0.0  # the station-keeping box: the linear law holds it
    assert OptimalSettings(hold_orbits=0.25).hold == 0.25
    assert OptimalSettings(terminal_in_plane=False, hold_orbits=0.0).hold == 0.0
    plant = short_plant()
    assert Transcription(plant, A_ONLY).tail == HOLD_STEPS
    assert Transcription(plant, OptimalSettings()).tail == 0


@pytest.mark.parametrize('value', [-0.1, math.nan, math.inf, 6.0, True, 'half'])
def test_the_settings_refuse_a_hold_outside_zero_to_max_orbits(value):
    with pytest.raises(ConfigError) as err:
        OptimalSettings(hold_orbits=value)
    assert f'hold_orbits = {value!r}: must be a finite number in [0, 5] (max_orbits)' \
        == str(err.value)


def test_the_verb_passes_the_hold_and_refuses_a_negative_one_before_any_solve(
        capsys, monkeypatch):
    from tether_hil import cli
    from tether_hil.analysis import optimal

    def no_work(*args, **kwargs):
        raise AssertionError('the solve started')
    monkeypatch.setattr(optimal, 'time_optimal', no_work)
    code = cli.main(['optimal', '--params-file', str(CONFIG / 'default.yaml'),
                     '--no-terminal-in-plane', '--hold-orbits', '-1'])
    err = capsys.readouterr().err
    assert code == 2 and 'hold_orbits = -1.0: must be a finite number in [0, 5]' in err
    seen = []

    def record(plant, settings, report):
        seen.append(settings)
        raise ConfigError('stop here')
    monkeypatch.setattr(optimal, 'time_optimal', record)
    cli.main(['optimal', '--params-file', str(CONFIG / 'default.yaml'),
              '--no-terminal-in-plane'])
    cli.main(['optimal', '--params-file', str(CONFIG / 'default.yaml'), '--hold-orbits', '0.2'])
    assert [s.hold for s in seen] == [0.5, 0.2]


def synthetic(phi_deg: list[float]) -> Trajectory:
    """Equilibrium states with the out-of-plane angles ``phi_deg`` (omega_phi 0)."""
    plant = short_plant()
    states = np.repeat(plant.system.equilibrium_state()[None, :], len(phi_deg), axis=0)
    states[:, PHI] = np.radians(phi_deg)
    steps = len(phi_deg) - 1
    return Trajectory(np.arange(steps + 1, dtype=np.int64) * 20 * 10 ** 9, states,
                      np.full(steps, -20.0), np.full(steps, -20.0), np.zeros(steps, bool))


@pytest.mark.parametrize('phi_deg, hold, met, words', [
    ([3.0, 2.5, 1.5, 1.5, 1.9, 1.5], 3, True,
     'terminal condition met at step 2 of 2 and held to step 5 (3 periods, 3 asked)'),
    ([3.0, 2.5, 1.5, 1.5, 2.5, 1.5], 3, False,
     'the hold is lost: the re-simulation meets the terminal condition at step 2 and leaves '
     'it at step 4 (A 2.5 deg), before the end of the hold at step 5'),
    ([3.0, 2.5, 2.5, 1.5, 1.5, 1.5], 3, False,
     'first meets the terminal condition at step 3, after the N = 2 claimed'),
    ([3.0, 2.5, 1.5, 1.5, 2.5, 1.5], 0, True, 'terminal condition met at step 2 of 5, path'),
])
def test_the_claim_asks_the_hold_from_the_first_reach_to_the_end(phi_deg, hold, met, words):
    plant = short_plant()
    tr = Transcription(plant, A_ONLY)
    first, ok, detail = check_claim(synthetic(phi_deg), plant, A_ONLY, tr.a1, hold)
    assert first == phi_deg.index(1.5) and ok is met and words in detail, detail


def test_the_viable_optimum_holds_the_target_inside_the_path_bounds(viable):
    assert viable.claim_met, viable.claim_detail
    assert viable.hold_steps == HOLD_STEPS and viable.profile.size == viable.steps + HOLD_STEPS
    assert viable.best.nodes.shape == (6, viable.steps + HOLD_STEPS + 1)
    # the NLP's own tail, and the plant's re-simulation of it: A <= 2 deg at every period
    # from the first reach (the bound) to the end of the hold
    tr = Transcription(viable.plant, A_ONLY)
    assert tr.amplitude_deg(viable.best.nodes, viable.steps) <= 2.0
    first = viable.reached_step
    assert first is not None and first <= viable.steps
    states = viable.trajectory.states
    amp = np.degrees(np.hypot(states[:, PHI], states[:, OMEGA_PHI] / viable.a1))
    assert np.all(amp[first:] <= 2.0) and amp[:first].min() > 2.0
    system = viable.plant.system
    length = states[:, LENGTH] / system.nominal_length
    assert 0.5 <= length.min() and length.max() <= 1.5 * (1 + 1e-6)
    theta = np.degrees(np.abs(states[:, THETA] - system.equilibrium_state()[THETA]))
    assert theta.max() <= 30.0
    assert not viable.trajectory.clamped.any()
    assert viable.orbits_to_target == pytest.approx(first * 20.0 / system.orbit_period)
    # the JSON and the bag's profile record name the hold
    s = viable.summary()
    assert (s['hold_orbits'], s['hold_steps']) == (0.1, HOLD_STEPS)
    assert s['claimed_orbits'] == pytest.approx(viable.steps * 20.0 / system.orbit_period)
    assert s['hold_amplitude_max_deg'] == pytest.approx(amp[first:].max())
    assert 'held to step' in s['claim']
    # the structure figures are the reach's: a tail is one of many that keep the target
    assert s['at_band_limit_fraction'] == at_limit_fraction(viable.profile[:viable.steps],
                                                            viable.plant)
    record = profile_record(viable)
    assert record['settings']['hold_orbits'] == 0.1 and record['hold_steps'] == HOLD_STEPS
    assert len(record['tensions_N']) == viable.steps + HOLD_STEPS


def largest_pull_after(result, periods: int) -> np.ndarray:
    """l [l*] over ``periods`` periods from the reach on, the band's largest pull held."""
    plant = result.plant
    profile = np.concatenate([result.profile[:result.steps],
                              np.full(periods, -plant.limits.tension_max)])
    states = resimulate(plant, profile).states[result.steps:]
    return states[:, LENGTH] / plant.system.nominal_length


def test_the_reach_alone_ends_unviable_and_the_hold_does_not(
        viable, reach_only):
    assert reach_only.claim_met and reach_only.hold_steps == 0
    end = reach_only.trajectory.states[-1]
    length_star = reach_only.plant.system.nominal_length
    # the ill-posed ending: at the 1.5 l* bound, still reeling out fast ...
    assert end[LENGTH] / length_star == pytest.approx(1.5, abs=1e-6)
    assert end[LENGTH_RATE] > 20.0
    # ... so even the largest pull takes l past 1.5 l* at the next period
    assert largest_pull_after(reach_only, 5)[1] > 1.5
    # the viable optimum's state at the reach is inside, and stays so over the hold
    at_reach = viable.trajectory.states[viable.steps]
    assert at_reach[LENGTH] / length_star < 1.45
    held = viable.trajectory.states[viable.steps:, LENGTH] / length_star
    assert held.size == HOLD_STEPS + 1 and held.max() <= 1.5 * (1 + 1e-6)
    # viability costs time: the reach alone is a lower bound of the viable one
    assert reach_only.steps < viable.steps


def test_minimum_energy_with_a_hold_keeps_the_target_over_the_tail(viable):
    settings = dataclasses.replace(A_ONLY, objective='energy', horizon_orbits=0.15,
                                   hold_orbits=0.05)
    result = time_optimal(short_plant(), settings)
    assert result.claim_met, result.claim_detail
    tail = math.ceil(0.05 * result.plant.system.orbit_period / 20.0)
    assert result.hold_steps == tail
    assert result.steps == math.ceil(0.15 * result.plant.system.orbit_period / 20.0)
    states = result.trajectory.states[result.reached_step:]
    assert np.degrees(np.hypot(states[:, PHI], states[:, OMEGA_PHI] / result.a1)).max() <= 2.0
    assert result.steps > viable.steps
