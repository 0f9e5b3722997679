"""tether-hil run end to end: three processes over DDS, the bag, the verdict."""
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.record import load_run
from tether_hil.bag import read_bag
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
ORBITS = 0.5  # 543 steps at the default 5 s period
RUN_TIMEOUT_S = 120  # per run (~5 s here); two runs fit in pytest's 300 s per test


FAULTS = {  # every fault type, the scheduled windows inside the 2715 s run
    'sensor_bias': [0.001, 0.0, 0.0, 0.0, 0.5, 0.0],
    'sensor_noise_std': [0.002, 1.0e-6, 0.002, 1.0e-6, 1.0, 0.001],
    'sensor_quantum': [0.0, 0.0, 0.0, 0.0, 0.1, 0.0],
    'fault_seed': 7,
    'command_delay_periods': 2,
    'command_drop_probability': 0.1,
    'actuator_time_constant': 10.0,
    'actuator_rate_limit': 2.0,
    'scheduled_faults': ['controller_silent 500 800', 'tension_stuck -30 1500 1700'],
}


def hil_run(run_program, bag_dir: Path, *extra: str, params: Path = CONFIG) -> dict:
    done = run_program([sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file',
                        str(params), '--orbits', str(ORBITS), '--bag', str(bag_dir),
                        '--json', *extra], RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stdout + done.stderr
    return json.loads(done.stdout)


def test_lockstep_run_equals_offline_simulation(tmp_path, run_program):
    result = hil_run(run_program, tmp_path / 'run')
    assert all(line.startswith(('PASS', 'SKIP')) for line in result['checks']), result['checks']
    plant = load_plant_config(CONFIG)
    steps = steps_for_orbits(plant, ORBITS)
    assert result['plant.step'] == steps  # typed values, not strings
    assert result['plant.bad_commands'] == 0
    assert result['plant.accepted_commands'] == steps  # no command lost
    # a state re-sent while its answer was on the way gets a second, identical answer,
    # which the plant ignores as a duplicate (or as stale once it has stepped twice)
    assert result['plant.stale_commands'] + result['plant.duplicate_commands'] \
        == result['repeated_commands']
    assert result['foreign_commands'] == 0 and result['plant.foreign_commands'] == 0
    assert result['plant.rtt_count'] == steps  # a round trip per step
    p50, p99, top = (result[f'plant.rtt_{k}_ms'] for k in ('p50', 'p99', 'max'))
    assert 0.0 < p50 <= p99 <= top
    assert (tmp_path / 'run.png').stat().st_size > 10_000  # the plot, beside the bag
    recorded = load_run(tmp_path / 'run')
    offline = simulate(plant, derive(load_controller_config(CONFIG)), steps)
    assert recorded.states.shape == offline.states.shape
    assert np.array_equal(recorded.states, offline.states)  # bit for bit
    assert np.array_equal(recorded.commands[:steps], offline.commanded)
    assert np.array_equal(recorded.applied[1:], offline.applied)


def test_two_lockstep_runs_record_identical_messages(tmp_path, run_program):
    hil_run(run_program, tmp_path / 'a', '--no-plot')
    hil_run(run_program, tmp_path / 'b', '--no-plot')
    a, b = read_bag(tmp_path / 'a'), read_bag(tmp_path / 'b')
    # Wall-clock artefacts differ: re-sends of a state whose answer was slow, receive
    # times, the rates on /diagnostics. Everything the loop computed is identical.
    run_a, run_b = load_run(tmp_path / 'a'), load_run(tmp_path / 'b')
    for field in ('state_stamps_ns', 'states', 'applied', 'command_stamps_ns', 'commands'):
        assert np.array_equal(getattr(run_a, field), getattr(run_b, field)), field
    assert set(a.topics) == set(b.topics)
    params_a, params_b = a.parameters, b.parameters
    for params, name in ((params_a, 'a'), (params_b, 'b')):
        assert Path(params['tether_recorder'].pop('bag_path')).name == name
    tokens = [{p.pop('pairing_token') for p in (params['tether_plant'],
                                                params['tether_controller'])}
              for params in (params_a, params_b)]
    assert len(tokens[0]) == len(tokens[1]) == 1 and tokens[0] != tokens[1]  # one per run
    assert params_a == params_b
    assert a.law == b.law


def test_faulted_lockstep_run_equals_offline_simulation(tmp_path, run_program):
    """Every fault type at once: the plant node and simulate share the fault code and seed."""
    doc = yaml.safe_load(CONFIG.read_text())
    doc['/**/tether_plant']['ros__parameters'].update(FAULTS)
    params = tmp_path / 'faulted.yaml'
    params.write_text(yaml.safe_dump(doc))
    result = hil_run(run_program, tmp_path / 'run', params=params)
    assert all(line.startswith(('PASS', 'SKIP')) for line in result['checks']), result['checks']
    assert any(line.startswith('PASS command-path replay') and '60 silent, 40 stuck' in line
               for line in result['checks']), result['checks']
    assert 'controller_silent 500 800' in result['plant.faults']
    assert int(result['plant.fault_dropped_steps']) > 0
    plant = load_plant_config(params)
    steps = steps_for_orbits(plant, ORBITS)
    recorded = load_run(tmp_path / 'run')
    offline = simulate(plant, derive(load_controller_config(params)), steps)
    assert np.array_equal(recorded.true_states, offline.states)  # bit for bit
    assert np.array_equal(recorded.states, offline.measured)
    assert not np.array_equal(offline.states, offline.measured)  # the sensor faults act
    assert np.array_equal(recorded.commands[:steps], offline.commanded)
    assert np.array_equal(recorded.applied[1:], offline.applied)
