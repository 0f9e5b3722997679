"""Law pump in the controller node: a lockstep HIL run reproduces the offline run bit for bit
and its bag passes ``bag check``."""
import json
import sys
from pathlib import Path

import numpy as np

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.record import load_run
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_sim.params import load_plant_config

PUMP = Path(__file__).resolve().parents[2] / 'config' / 'pump.yaml'
ORBITS = 0.5  # 543 steps: the bang-bang pumping phase, where the band's limits are hit
RUN_TIMEOUT_S = 120


def test_pump_lockstep_run_replays_and_passes_bag_check(tmp_path, run_program):
    bag = tmp_path / 'pump'
    done = run_program([sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file',
                        str(PUMP), '--orbits', str(ORBITS), '--bag', str(bag), '--no-plot',
                        '--json'], RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout)
    assert all(line.startswith(('PASS', 'SKIP')) for line in result['checks']), result['checks']
    plant = load_plant_config(PUMP)
    steps = steps_for_orbits(plant, ORBITS)
    offline = simulate(plant, derive(load_controller_config(PUMP)), steps)
    recorded = load_run(bag)
    assert np.array_equal(recorded.states, offline.states)  # bit for bit
    assert np.array_equal(recorded.commands[:steps], offline.commanded)
    assert (offline.clamped.mean()) > 0.3  # the run did pump at the band's limits
    check = run_program([sys.executable, '-m', 'tether_hil.cli', 'bag', 'check', str(bag),
                         '--json'], RUN_TIMEOUT_S)
    assert check.returncode == 0, check.stdout + check.stderr
    findings = {f['check']: f for f in json.loads(check.stdout)['findings']}
    assert 'bit for bit' in findings['controller replay']['detail']
    assert findings['decay']['status'] == 'SKIP'
