"""Law mpc through ``tether-hil run`` (issue 26): the planner in the controller node, in
lockstep, on the short problem of test/unit/test_mpc.py (20 s hold, 2 deg); its bag passes
``bag check``, the planner replayed bit for bit, and equals the offline run."""
import json
import math
import sys
from pathlib import Path

import numpy as np

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.record import load_run
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_sim.params import load_plant_config

MPC = Path(__file__).resolve().parents[2] / 'config' / 'mpc.yaml'
ORBITS = 0.8  # 217 steps of 20 s: the arrival (~0.42 orbit) and the box after it
RUN_TIMEOUT_S = 1500  # the first search, then the replay's, on a loaded machine


def test_lockstep_mpc_run_passes_bag_check_and_equals_offline(tmp_path, run_program):
    params = tmp_path / 'short_mpc.yaml'
    params.write_text(MPC.read_text().replace('control_period: 5.0 ', 'control_period: 20.0')
                      .replace('[0.17453292519943295,', f'[{math.radians(2.0)!r},'))
    done = run_program([sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file',
                        str(params), '--orbits', str(ORBITS), '--bag', str(tmp_path / 'run'),
                        '--no-plot', '--json'], RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout)
    assert all(line.startswith(('PASS', 'SKIP')) for line in result['checks']), result['checks']
    assert any(line.startswith('PASS controller replay') and 'law mpc' in line
               for line in result['checks'])
    assert result['controller.mpc_plans'] >= 2 and result['controller.mpc_fallbacks'] == 0
    assert result['orbits_to_target'] is not None
    plant = load_plant_config(params)
    steps = steps_for_orbits(plant, ORBITS)
    offline = simulate(plant, derive(load_controller_config(params)), steps)
    recorded = load_run(tmp_path / 'run')
    assert np.array_equal(recorded.states, offline.states)  # bit for bit
