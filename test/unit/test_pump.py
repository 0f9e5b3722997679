"""Law pump (issue 14, item 2): a tension wave at twice the libration frequency,
phase-locked to psi = l phi, on the linear law; the terminal box and the path constraints."""
import dataclasses
import json
import math
from pathlib import Path
from typing import Optional

import numpy as np
import pytest

from tether_controller.law import LawBank, derive
from tether_controller.law.pump import GUARD_END
from tether_controller.params import load_controller_config
from tether_hil.analysis.optimal import orbits_to_terminal
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import RunRecord
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.trajectory import Trajectory
from tether_hil.present.trajectory_bag import recorded_parameters
from tether_sim.model import LENGTH, LENGTH_RATE, OMEGA_PHI, OMEGA_THETA, PHI, THETA, TetherSystem
from tether_sim.params import PlantConfig, TensionLimits, load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
PUMP = CONFIG / 'pump.yaml'
DEFAULT = CONFIG / 'default.yaml'
MU = 3.986004418e14
# issue 14's path constraints (its terminal box: tether_hil.analysis.optimal.terminal_mask)
PATH_THETA, PATH_LENGTH = math.radians(30.0), 0.5  # [rad], [l*]
# the time-optimal orbits to the terminal box (tether-hil optimal, re-simulated by the plant)
TIME_OPTIMAL = {'default': 0.932, 'inward': 0.928, 'high_orbit': 0.640}
# law pump's parameters, the pumping poles included, as config/pump.yaml gives them
PUMP_KEYS = ('pump_gain', 'pump_phase', 'pump_on_amplitude', 'pump_off_amplitude',
             'pump_settle_poles', 'closed_loop_poles')


@dataclasses.dataclass(frozen=True)
class Verdict:
    """A run against issue 14's target: the first time from which A <= 1 deg and the
    in-plane motion is in the terminal box until the end (None: not reached), and the
    path maxima."""

    orbits_to_target: Optional[float]
    theta_max: float  # [rad]
    length_max: float  # max |l - l*| / l*
    pull_min: float  # min -T applied [N]
    pull_max: float


def verdict(plant: PlantConfig, a1: float, traj: Trajectory) -> Verdict:
    sys_ = plant.system
    s, ls = traj.states, sys_.nominal_length
    theta = np.abs(np.remainder(s[:, THETA] - sys_.equilibrium_state()[THETA] + math.pi,
                                2.0 * math.pi) - math.pi)
    return Verdict(orbits_to_terminal(traj, plant, a1), float(theta.max()),
                   float(np.max(np.abs(s[:, LENGTH] / ls - 1.0))),
                   float((-traj.applied).min()), float((-traj.applied).max()))


def run_case(plant: PlantConfig, config, orbits: float) -> tuple[Verdict, Trajectory]:
    law = derive(config)
    traj = simulate(plant, law, steps_for_orbits(plant, orbits))
    return verdict(plant, law.a1, traj), traj


def assert_path_and_band(v: Verdict, limits: TensionLimits) -> None:
    assert v.theta_max <= PATH_THETA and v.length_max <= PATH_LENGTH
    assert limits.tension_min <= v.pull_min <= v.pull_max <= limits.tension_max


def law_states(n: int, seed: int) -> np.ndarray:
    """States of the default system: amplitudes 0..40 deg (through A_off and A_on), the
    tether from 0.3 to 1.7 l*, every rate, theta~ wrapped, and the exact equilibrium."""
    sys_ = load_plant_config(PUMP).system
    eq = sys_.equilibrium_state()
    rng = np.random.default_rng(seed)
    scale = np.array([0.7, 2.5e-3, 4.0, 3e-3, 14000.0, 40.0])
    x = eq + rng.uniform(-1.0, 1.0, (n, 6)) * scale
    x[: n // 4, :2] *= 0.03  # A around A_off..A_on (0.86..1.05 deg), where w is in (0, 1)
    x[n // 4: n // 2, 2:] = eq[2:] + rng.uniform(-1.0, 1.0, (n // 4, 4)) * np.array(
        [0.3, 1e-3, 8000.0, 10.0])  # in-plane swings through the guard
    x[-1] = eq  # A = 0, rho = 0: no division
    return x


def test_pump_command_is_finite_and_in_the_band():
    law = derive(load_controller_config(PUMP))
    lim = law.limits
    for x in law_states(3000, 1):
        t = law.tension(tuple(x))
        assert math.isfinite(t)
        command, clamped = law.command(tuple(x))
        assert -lim.tension_max <= command <= -lim.tension_min
        assert clamped == (not -lim.tension_max <= t <= -lim.tension_min)


def test_pump_bank_equals_the_scalar_law_bit_for_bit_in_every_regime():
    law = derive(load_controller_config(PUMP))
    x = law_states(4000, 2)
    pump = law.pump
    dth = np.remainder(x[:, THETA] + math.pi, 2.0 * math.pi) - math.pi
    w = np.array([pump.terms(s[PHI], s[OMEGA_PHI], d, s[OMEGA_THETA], s[LENGTH],
                             s[LENGTH_RATE])[0] for s, d in zip(x, dth)])
    assert (w == 0.0).any() and (w == 1.0).any() and ((0.0 < w) & (w < 1.0)).sum() > 100
    scalar = np.array([law.tension(tuple(s)) for s in x])
    assert np.array_equal(law.tension_array(tuple(x.T)), scalar)
    others = derive(load_controller_config(DEFAULT))
    which = np.arange(x.shape[0]) % 2
    mixed = LawBank([law, others], which).tension(tuple(x.T))
    assert np.array_equal(mixed, np.where(which == 0, scalar,
                                          [others.tension(tuple(s)) for s in x]))


@pytest.mark.parametrize('case', ['default.yaml', 'cases/high_orbit.yaml'])
def test_pulse_shape_reaches_the_band_limits_with_the_mean_at_the_nominal_tension(case):
    """pump_shape pulse (issue 26): with full pumping and no in-plane offset, the tension
    is at one band limit or the other, the share of phases at the slack end is arccos(c0)
    / pi, and the mean over the libration's phase is T*; the bank follows the scalar law."""
    path = CONFIG / case
    law = derive(load_controller_config(path).with_law('pump', pump_shape='pulse'))
    lim, system = law.limits, law.system
    eq = system.equilibrium_state()
    amp, a1 = math.radians(5.0), law.a1
    phases = (np.arange(20_000) + 0.5) * (2.0 * math.pi / 20_000)  # of psi = A cos s
    x = np.tile(eq, (phases.size, 1))
    x[:, PHI], x[:, OMEGA_PHI] = amp * np.cos(phases), -amp * a1 * np.sin(phases)
    pulls = -np.array([law.tension(tuple(s)) for s in x])
    assert set(np.round(pulls, 9)) == {lim.tension_min, lim.tension_max}
    assert np.mean(pulls) == pytest.approx(system.nominal_tension_magnitude(), rel=1e-3)
    assert np.array_equal(law.tension_array(tuple(x.T)), -pulls)
    assert law.summary()['pump_shape'] == 'pulse' and 'pump_wave_amplitude_N' not in \
        law.summary()


def test_pump_fades_with_the_in_plane_swing():
    law = derive(load_controller_config(PUMP))
    ls = law.system.nominal_length
    phi = math.radians(5.0)  # well above A_on
    assert law.pump.terms(phi, 0.0, 0.0, 0.0, ls, 0.0)[0] == 1.0
    # a swing at the guard's end (rho = GUARD_END in l~): no pumping, the linear law alone
    assert law.pump.terms(phi, 0.0, 0.0, 0.0, ls * (1.0 + GUARD_END), 0.0) == (0.0, 0.0)
    assert law.pump.terms(math.radians(0.5), 0.0, 0.0, 0.0, ls, 0.0) == (0.0, 0.0)


def test_default_case_reaches_the_terminal_box_inside_the_path_constraints():
    """config/pump.yaml (300 km, 20 km, 500 kg, 5..100 N, 5 s, phi from 10 deg): A <= 1 deg
    with the in-plane motion in the terminal box within 1.5 x the time-optimal orbits (the
    issue's bound; measured 1.394 of 1.398), staying there to the end of 3 orbits, the path
    constraints and the band held all along; bang-bang while it pumps."""
    plant = load_plant_config(PUMP)
    v, traj = run_case(plant, load_controller_config(PUMP), 3.0)
    assert v.orbits_to_target is not None
    assert v.orbits_to_target <= 1.5 * TIME_OPTIMAL['default']
    assert_path_and_band(v, plant.limits)
    first = traj.applied[:steps_for_orbits(plant, 0.5)]
    assert np.mean((first == -plant.limits.tension_min) | (first == -plant.limits.tension_max)
                   ) > 0.3  # at the band's limits a third of the time or more


@pytest.mark.parametrize('name, orbits', [
    ('inward', 1.6 * TIME_OPTIMAL['inward']),  # the bound: met (measured 1.478)
    ('high_orbit', 2.0),  # 1.6 x 0.640 = 1.02: not met (measured 1.57, README)
    ('long_tether', 2.0),  # bound not computed (measured 1.95)
])
def test_shipped_cases_reach_the_terminal_box(name, orbits):
    """The issue's other cases under config/pump.yaml's parameters: the terminal box within
    ``orbits``, inside the path constraints and the case's band."""
    path = CONFIG / 'cases' / f'{name}.yaml'
    plant = load_plant_config(path)
    config = load_controller_config(path).with_law(
        'pump', **{k: getattr(load_controller_config(PUMP), k) for k in PUMP_KEYS})
    v, _ = run_case(plant, config, 3.0)
    assert v.orbits_to_target is not None and v.orbits_to_target <= orbits
    assert_path_and_band(v, plant.limits)


def generated_case(seed: int) -> tuple[PlantConfig, object]:
    """A seeded configuration: 300..1000 km, l* 5..50 km, m 100..1000 kg, outward, phi from
    10 deg, band [0.05..0.3, 1.8..3] x the equilibrium tension 3 m Omega^2 l* (about)."""
    rng = np.random.default_rng(seed)
    sys_ = TetherSystem(6_378_137.0 + rng.uniform(300e3, 1000e3), MU, rng.uniform(100.0, 1000.0),
                        rng.uniform(5e3, 50e3), 'outward')
    nominal = sys_.nominal_tension_magnitude()
    limits = TensionLimits(nominal * rng.uniform(0.05, 0.3), nominal * rng.uniform(1.8, 3.0))
    plant = dataclasses.replace(load_plant_config(PUMP), system=sys_, limits=limits)
    return plant, dataclasses.replace(load_controller_config(PUMP), system=sys_, limits=limits)


@pytest.mark.parametrize('seed', range(6))
def test_generated_configuration_reaches_the_terminal_box(seed):
    """Horizon 6 orbits, target within 3.5: the pumping rate is set by the room below the
    nominal tension (the wave clips there first); over 12 seeds with 0.7..0.95 T* of room
    the law took 1.47..2.98 orbits (slowest: seed 1, the least room, 0.71 T*)."""
    plant, config = generated_case(seed)
    v, _ = run_case(plant, config, 6.0)
    assert v.orbits_to_target is not None and v.orbits_to_target <= 3.5, v
    assert_path_and_band(v, plant.limits)


def test_pump_replays_bit_for_bit_and_skips_the_decay_claim():
    plant = load_plant_config(PUMP)
    law = derive(load_controller_config(PUMP))
    traj = simulate(plant, law, steps_for_orbits(plant, 2.0))
    run = RunRecord(recorded_parameters(PUMP), traj.stamps_ns, traj.states,
                    np.concatenate([[0.0], traj.applied]), traj.stamps_ns[:-1],
                    traj.commanded, law_record=json.loads(json.dumps(law.summary())))
    findings = {f.check: f for f in check_run(run)}
    assert all(f.ok for f in findings.values()), [f.line() for f in findings.values()]
    assert 'bit for bit' in findings['controller replay'].detail
    assert findings['decay'].skipped and 'law pump' in findings['decay'].detail
    edited = dataclasses.replace(run, commands=run.commands + np.where(
        np.arange(run.commands.size) == 700, 1e-9, 0.0))
    assert not {f.check: f for f in check_run(edited)}['controller replay'].ok


def test_pump_summary_names_its_parameters():
    summary = derive(load_controller_config(PUMP)).summary()
    assert summary['law'] == 'pump'
    assert summary['pump_gain'] == 2.91 and summary['pump_settle_poles'][0] == -3.61
    assert summary['pump_wave_amplitude_N'] == pytest.approx(
        2.91 * load_plant_config(PUMP).system.nominal_tension_magnitude())
    json.dumps(summary, allow_nan=False)


@pytest.mark.parametrize('changes, message', [
    ({'pump_gain': 0.0}, 'pump_gain = 0.0: must be > 0'),
    ({'pump_gain': math.inf}, 'pump_gain = inf: must be a finite number'),
    ({'pump_phase': 4.0}, 'pump_phase = 4.0: must be in [-pi, pi]'),
    ({'pump_on_amplitude': 0.0}, 'pump_on_amplitude = 0.0: must be in (0, pi/2)'),
    ({'pump_off_amplitude': 2.0}, 'pump_off_amplitude = 2.0: must be in (0, pi/2)'),
    ({'pump_off_amplitude': 0.02}, 'pump_off_amplitude = 0.02 must be < pump_on_amplitude'),
    ({'pump_settle_poles': (-1.0, -2.0, 0.5, -3.0)}, 'pump_settle_poles[2] = 0.5: must be < 0'),
    ({'pump_settle_poles': (-1.0, -2.0)}, 'pump_settle_poles = [-1.0, -2.0]: needs 4 values'),
    ({'n_bar': 1e5}, "n_bar = 100000.0: not used by law 'pump'"),
    ({'schedule_fraction': 0.5}, "schedule_fraction = 0.5: not used by law 'pump'"),
])
def test_bad_pump_configs_are_refused(changes, message):
    with pytest.raises(ValueError) as err:
        dataclasses.replace(load_controller_config(PUMP), **changes)
    assert message in str(err.value)


def test_pump_parameters_are_refused_for_other_laws():
    with pytest.raises(ValueError, match="pump_gain = 2.0: not used by law 'centre_manifold'"):
        dataclasses.replace(load_controller_config(DEFAULT), pump_gain=2.0)
