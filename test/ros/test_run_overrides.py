"""tether-hil run: its options win over the params file, and the bag records what ran.

rclpy stores ``-p name:=value`` under ``/**``, which a node's own section of the file beats;
run passes its options as a node-scoped params file after the user's, so here a file that
says lockstep, time_scale 1, stop_after_steps 300 and names another bag (overwrite: true)
still runs what the options ask.
"""
import json
import sys
from pathlib import Path

import yaml

from tether_hil.bag import read_bag
from tether_hil.offline.loop import steps_for_orbits
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
ORBITS = 0.5  # 543 steps: ~5 s of wall time at time scale 500
RUN_TIMEOUT_S = 180


def test_run_options_beat_the_files_node_sections(tmp_path, run_program):
    doc = yaml.safe_load(CONFIG.read_text())
    doc['/**/tether_plant']['ros__parameters'].update(mode='lockstep', time_scale=1.0,
                                                      stop_after_steps=300)
    elsewhere = tmp_path / 'elsewhere'
    doc['tether_recorder'] = {'ros__parameters': {'bag_path': str(elsewhere),
                                                  'overwrite': True}}
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump(doc))
    bag_dir = tmp_path / 'run'
    done = run_program([sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file',
                        str(params), '--orbits', str(ORBITS), '--bag', str(bag_dir),
                        '--mode', 'realtime', '--time-scale', '500', '--no-plot', '--json'],
                       RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'in realtime mode' in done.stderr
    steps = steps_for_orbits(load_plant_config(CONFIG), ORBITS)
    result = json.loads(done.stdout)
    assert result['steps'] == steps  # not the file's 300
    assert result['plant.step'] == steps  # typed: an int, not '543'
    assert isinstance(result['plant.accepted_commands'], int)
    assert not elsewhere.exists()  # the file's bag_path did not win
    recorded = read_bag(bag_dir).parameters
    plant = recorded['tether_plant']
    assert (plant['mode'], plant['time_scale'], plant['stop_after_steps']) == (
        'realtime', 500.0, steps)
    assert plant['wait_for_subscribers'] == 2 and plant['wait_for_nodes'] == ['tether_recorder']
    recorder = recorded['tether_recorder']
    assert (recorder['bag_path'], recorder['overwrite']) == (str(bag_dir), False)
    assert recorded['tether_controller']['use_sim_time'] is True
    overrides = yaml.safe_load((tmp_path / 'run.logs' / 'overrides.yaml').read_text())
    assert overrides['/tether_plant']['ros__parameters']['mode'] == 'realtime'
