"""Law mpc (issue 26, item 1): the time-optimal problem re-solved from the measured state
over a shrinking horizon; its parameters, its safety, the plan's layout, and on a short
problem (20 s hold, 2 deg) its run against its own bound and its bit-for-bit replay."""
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tether_controller.law import LawBank, derive
from tether_controller.law.mpc import MpcPlanner, controller_answer, mpc_values, shifted
from tether_controller.law.transcription import Solve
from tether_controller.params import DEFAULT_MPC, DEFAULT_SETTLE_POLES, load_controller_config
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import RunRecord
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import orbits_to_terminal, summarize
from tether_hil.present.trajectory_bag import recorded_parameters
from tether_rig.errors import ConfigError
from tether_sim.model import LENGTH, THETA
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
MPC = CONFIG / 'mpc.yaml'
DEFAULT = CONFIG / 'default.yaml'


def short_case(folder: Path) -> Path:
    """config/mpc.yaml at a 20 s hold from 2 deg: the search takes seconds, not minutes."""
    text = MPC.read_text().replace('control_period: 5.0 ', 'control_period: 20.0').replace(
        '[0.17453292519943295,', f'[{math.radians(2.0)!r},')
    path = folder / 'short_mpc.yaml'
    path.write_text(text)
    return path


def test_config_mpc_is_the_default_case_under_law_mpc():
    config = load_controller_config(MPC)
    assert config.law == 'mpc' and config.control_period == 5.0
    assert config.mpc == DEFAULT_MPC
    assert config.poles == DEFAULT_SETTLE_POLES  # its station keeping
    assert load_plant_config(MPC).system == load_plant_config(DEFAULT).system


@pytest.mark.parametrize('changes, message', [
    ({'mpc_replan_periods': 0}, 'mpc_replan_periods = 0: must be an integer >= 1'),
    ({'mpc_replan_periods': 2.5}, 'mpc_replan_periods = 2.5: must be an integer >= 1'),
    ({'mpc_max_iter': 0}, 'mpc_max_iter = 0: must be an integer >= 1'),
    ({'mpc_target_deg': 1.5}, 'mpc_target_deg = 1.5: must be in (0, 1]'),
    ({'mpc_target_deg': math.nan}, 'mpc_target_deg = nan: must be a finite number'),
    ({'mpc_max_orbits': -1.0}, 'mpc_max_orbits = -1.0: must be in (0, 100] orbits'),
    ({'mpc_box_fraction': 0.0}, 'mpc_box_fraction = 0.0: must be in (0, 1]'),
    ({'pump_gain': 2.0}, "pump_gain = 2.0: not used by law 'mpc'"),
])
def test_bad_mpc_configs_are_refused(changes, message):
    with pytest.raises(ConfigError) as err:
        dataclasses.replace(load_controller_config(MPC), **changes)
    assert message in str(err.value)


def test_the_plan_ends_in_its_share_of_the_in_plane_box():
    planner = MpcPlanner(derive(load_controller_config(MPC)))
    full = MpcPlanner(derive(dataclasses.replace(load_controller_config(MPC),
                                                 mpc_box_fraction=1.0)))
    for tr in (planner.search, planner.transcription):
        low, high = tr._terminal
        wide_low, wide_high = full.search._terminal
        assert np.allclose((high - low)[2:], DEFAULT_MPC.box_fraction
                           * (wide_high - wide_low)[2:])
        assert np.array_equal(low[:2], wide_low[:2])  # phi's bound unchanged


def test_mpc_parameters_are_refused_for_other_laws():
    with pytest.raises(ConfigError, match="mpc_replan_periods = 5: not used by law 'pump'"):
        dataclasses.replace(load_controller_config(CONFIG / 'pump.yaml'), mpc_replan_periods=5)


def test_batch_tools_refuse_law_mpc():
    law = derive(load_controller_config(MPC))
    with pytest.raises(ConfigError, match='law mpc re-plans from the states it has seen'):
        LawBank((law,), np.zeros(3, dtype=np.intp))


def test_a_bad_state_gets_the_fail_safe_and_starts_no_solve():
    law = derive(load_controller_config(MPC))
    planner = MpcPlanner(law)
    state = list(load_plant_config(MPC).system.equilibrium_state())
    state[LENGTH] = math.nan
    command = planner.command(0, state)
    assert command.tension == law.nominal_tension() and command.fail_safe
    assert planner.stats.plans == 0 and planner.in_force[0] is None
    assert mpc_values(planner.command)['mpc_plans'] == 0
    assert mpc_values(controller_answer(law, 'realtime'))['mpc_fallbacks'] == 0
    assert mpc_values(controller_answer(derive(load_controller_config(DEFAULT)),
                                        'lockstep')) == {}


def test_a_step_is_solved_once_and_only_every_replan_periods_before_the_arrival():
    """A state the plant re-sent while its solve ran gets that solve's plan, no second solve
    (the replay solves each step once); none is due within MIN_LEFT of the arrival."""
    planner = MpcPlanner(derive(load_controller_config(MPC)))
    every = DEFAULT_MPC.replan_periods
    assert planner.due(0) and not planner.due(every)  # the first search, then nothing yet
    planner.arrival, planner.solved_step = 10 * every, 0
    assert not planner.due(0) and not planner.due(every - 1) and planner.due(every)
    planner.solved_step = every
    assert not planner.due(every) and planner.due(2 * every)
    assert not planner.due(10 * every - 1) and not planner.due(10 * every)


def test_the_plan_shifted_keeps_the_nlp_layout():
    """States node by node then tensions (lam_x), defects node by node (lam_g): a shift by
    s drops the first s of each."""
    n = 5
    nodes = np.arange(6 * (n + 1), dtype=float).reshape((6, n + 1), order='F')
    tensions = -np.arange(1.0, n + 1.0)
    lam_x = np.concatenate([nodes.ravel(order='F'), 100.0 + tensions])
    lam_g = np.arange(6 * n, dtype=float) + 1000.0
    plan = Solve('x', n, 'Solve_Succeeded', 0.9, 0.0, True, 1, 0.0, tensions, nodes,
                 (lam_x, lam_g))
    t, z, (lx, lg) = shifted(plan, 2)
    assert list(t) == [-3.0, -4.0, -5.0]
    assert np.array_equal(z, nodes[:, 2:])
    assert np.array_equal(lx, np.concatenate([nodes[:, 2:].ravel(order='F'),
                                              100.0 + tensions[2:]]))
    assert np.array_equal(lg, lam_g[12:])


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    """(plant, law, planner, trajectory) of the short case, 1.5 orbits."""
    path = short_case(tmp_path_factory.mktemp('mpc'))
    plant, law = load_plant_config(path), derive(load_controller_config(path))
    planner = MpcPlanner(law)
    traj = simulate(plant, law, steps_for_orbits(plant, 1.5), None, planner.command)
    return path, plant, law, planner, traj


def test_mpc_reaches_the_box_near_its_own_bound_inside_the_constraints(short_run):
    """The box held to the end within 1.3 x the first search's arrival (the time-optimal
    horizon of the measured start to 0.97 deg, as tether-hil optimal finds it from one
    guess; 1.24 x here, where the coarse 20 s hold leaves the in-plane rates at the box's
    edge: the default case is measured in bench/mpc.py), every command finite and in the
    band, the path constraints held."""
    _, plant, law, planner, traj = short_run
    bound = planner.stats.horizon_steps * plant.control_period / plant.system.orbit_period
    reached = orbits_to_terminal(traj, plant, law.a1)
    assert reached is not None and reached <= 1.3 * bound, (reached, bound)
    pulls = -traj.commanded
    assert np.isfinite(pulls).all()
    assert pulls.min() >= plant.limits.tension_min and pulls.max() <= plant.limits.tension_max
    theta = np.abs(traj.states[:, THETA] - plant.system.equilibrium_state()[THETA])
    assert theta.max() <= math.radians(30.0) * (1 + 1e-6)
    length = traj.states[:, LENGTH] / plant.system.nominal_length
    assert 0.5 / (1 + 1e-6) <= length.min() and length.max() <= 1.5 * (1 + 1e-6)
    summary = summarize(traj, law) | planner.summary()
    assert summary['mpc_plans'] >= 2 and 'lambda' not in summary
    json.dumps(summary, allow_nan=False)


def test_mpc_replays_bit_for_bit_and_a_changed_command_fails(short_run):
    path, plant, law, _, traj = short_run
    run = RunRecord(recorded_parameters(path), traj.stamps_ns, traj.states,
                    np.concatenate([[0.0], traj.applied]), traj.stamps_ns[:-1],
                    traj.commanded, law_record=json.loads(json.dumps(law.summary())))
    findings = {f.check: f for f in check_run(run)}
    assert all(f.ok for f in findings.values()), [f.line() for f in findings.values()]
    assert 'bit for bit by law mpc' in findings['controller replay'].detail
    edited = dataclasses.replace(run, commands=run.commands + np.where(
        np.arange(run.commands.size) == 150, 1e-9, 0.0))
    assert not {f.check: f for f in check_run(edited)}['controller replay'].ok
