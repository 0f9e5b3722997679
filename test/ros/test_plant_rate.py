"""A realtime run at a plant_rate above 1/control_period, with the controller on its own
clock: a state per physics step, every applied command explained, the replay check passes."""
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from tether_hil.analysis.replay.record import load_run
from tether_hil.offline.loop import steps_for_orbits
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
ORBITS = 0.05  # 272 s of simulation: 2716 physics steps of 0.1 s, 54 control periods
PLANT_RATE = 10.0  # [Hz]: 50 physics steps per 5 s control period
TIME_SCALE = 50.0  # a step every 2 ms of wall time, a command every 0.1 s
RUN_TIMEOUT_S = 120


def rate_params(path: Path) -> Path:
    """config/default.yaml in realtime (mode and time_scale shared, so the controller runs
    on its own clock) at PLANT_RATE."""
    doc = yaml.safe_load(CONFIG.read_text())
    doc['/**']['ros__parameters'] |= {'mode': 'realtime', 'time_scale': TIME_SCALE}
    doc['/**/tether_plant']['ros__parameters']['plant_rate'] = PLANT_RATE
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_own_clock_realtime_run_passes_its_replay(tmp_path, run_program):
    """The controller on its own timer, the plant at 50 physics steps per control period."""
    params = rate_params(tmp_path / 'rate.yaml')
    bag_dir = tmp_path / 'run'
    done = run_program([sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file',
                        str(params), '--orbits', str(ORBITS), '--bag', str(bag_dir),
                        '--no-plot', '--json'], RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout)
    assert all(line.startswith(('PASS', 'SKIP')) for line in result['checks']), result['checks']
    assert result['controller.mode'] == 'realtime'  # on its own timer, not per state
    assert isinstance(result['plant.overruns'], int)  # reported by the run
    assert result['plant.period_count'] > 0

    plant = load_plant_config(params)
    steps = steps_for_orbits(plant, ORBITS)
    assert steps == round(ORBITS * plant.system.orbit_period * PLANT_RATE)
    run = load_run(bag_dir)
    # a state per physics step, from 0 to the last
    assert np.array_equal(run.state_stamps_ns, np.arange(steps + 1) * plant.step_ns)
    # the controller answers the latest state it has, not each one (at most one command per
    # state; fewer unless the plant ran 50 times slower than planned)
    assert 0 < run.commands.size < run.state_stamps_ns.size
    assert set(run.command_stamps_ns.tolist()) <= set(run.state_stamps_ns.tolist())
    # every step names the command it applied: a recorded one, or none (nominal tension)
    named = run.applied_stamps[1:]
    assert set(named[named >= 0].tolist()) <= set(run.command_stamps_ns.tolist())
    by_stamp = dict(zip(run.command_stamps_ns.tolist(), run.commands.tolist()))
    nominal = -plant.system.nominal_tension_magnitude()
    assert [by_stamp.get(s, nominal) for s in named.tolist()] == run.requested[1:].tolist()

    check = run_program([sys.executable, '-m', 'tether_hil.cli', 'bag', 'check',
                         str(bag_dir)], RUN_TIMEOUT_S)
    assert check.returncode == 0, check.stdout + check.stderr
    assert 'PASS tensions explained' in check.stdout
