"""A controller brought to the rig: ``examples/external_controller.py`` (nothing of this
project imported) drives the plant through ``tether-hil run --controller external``, and
``bag check`` and ``bag report`` pass; the open bench (``command_seal: off``)."""
import json
import os
import sys
import time
from pathlib import Path

import pytest
import yaml

from tether_hil.offline.loop import steps_for_orbits
from tether_hil.rig.supervisor import Supervisor
from tether_sim.params import load_plant_config

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'default.yaml'
EXAMPLE = ROOT / 'examples' / 'external_controller.py'
ORBITS = '0.2'
STEPS = steps_for_orbits(load_plant_config(CONFIG), float(ORBITS))  # 217 at the default 5 s
RUN_TIMEOUT_S = 150
TOKEN = 'run-external-test'
START_TIMEOUT_S = 60.0  # a controller process up (rclpy imported) on a loaded machine
OPEN_BENCH = ('-p', 'verify_states:=false')  # the example without the token: any state


@pytest.fixture
def controllers(tmp_path):
    """``start(token)``: the example controller as a process on this session's domain,
    stopped at teardown (only the processes started here)."""
    with Supervisor(tmp_path / 'controller_logs') as supervisor:
        def start(token: str, name: str = 'example', *ros_args: str):
            return supervisor.start(name, [sys.executable, str(EXAMPLE), '--ros-args',
                                           '--params-file', str(CONFIG),
                                           '-p', f'pairing_token:={token}', *ros_args])
        yield start


def external_run(run_program, bag: Path, *extra: str, params: Path = CONFIG,
                 plot: bool = False):
    return run_program([sys.executable, '-m', 'tether_hil.cli', 'run', '--controller',
                        'external', '--params-file', str(params), '--orbits', ORBITS,
                        '--bag', str(bag), '--domain-id', os.environ['ROS_DOMAIN_ID'],
                        *(() if plot else ('--no-plot',)), *extra], RUN_TIMEOUT_S)


def bag_tool(run_program, verb: str, bag: Path, *extra: str):
    return run_program([sys.executable, '-m', 'tether_hil.cli', 'bag', verb, str(bag),
                        *extra], RUN_TIMEOUT_S)


def test_the_example_drives_the_plant_and_its_bag_checks_and_reports(tmp_path, run_program,
                                                                     controllers):
    controllers(TOKEN)
    done = external_run(run_program, tmp_path / 'run', '--pairing-token', TOKEN, '--json',
                        plot=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / 'run.png').stat().st_size > 10_000  # plotted without a law record
    result = json.loads(done.stdout)
    assert result['controller'] == 'external' and result['pairing_token'] == TOKEN
    assert result['ros_domain_id'] == int(os.environ['ROS_DOMAIN_ID'])
    assert result['namespace'] == '/' and result['law'] == 'external'
    assert f'pairing_token {TOKEN}' in done.stderr  # printed for the controller's team
    assert result['plant.accepted_commands'] == STEPS and result['foreign_commands'] == 0
    check = bag_tool(run_program, 'check', tmp_path / 'run')
    assert check.returncode == 0, check.stdout + check.stderr
    lines = check.stdout.splitlines()
    assert any(line.startswith('SKIP controller replay: not checked: external controller')
               for line in lines), lines
    for name in ('plant replay', 'command integrity', 'tensions explained', 'continuity',
                 'planned length', 'mode'):
        assert any(line.startswith(f'PASS {name}:') for line in lines), (name, lines)
    report = bag_tool(run_program, 'report', tmp_path / 'run', '--json', '--optimal', '0.1')
    assert report.returncode == 0, report.stdout + report.stderr
    card = json.loads(report.stdout)
    assert card['controller'] == 'external' and card['law'] is None
    assert card['on_time'] == STEPS and card['late'] == card['missing'] == 0
    assert card['fail_safe_steps'] == 0 and card['refused']['foreign_commands'] == 0
    assert 0.0 < card['rtt_ms']['p50'] <= card['rtt_ms']['p99'] <= card['rtt_ms']['max']
    assert card['optimal_orbits'] == 0.1


def test_an_external_run_without_a_controller_gives_up_after_the_timeout(tmp_path,
                                                                         run_program):
    done = external_run(run_program, tmp_path / 'run', '--pair-timeout', '3')
    assert done.returncode == 3, done.stdout + done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith('tether-hil:')]
    assert len(errors) == 1 and 'no controller paired within 3 s' in errors[0], done.stderr
    assert 'waiting for a controller to pair' in done.stderr  # progress meanwhile


def open_bench(tmp_path: Path) -> Path:
    params = yaml.safe_load(CONFIG.read_text())
    params['/**/tether_plant']['ros__parameters']['command_seal'] = 'off'  # dumped quoted
    path = tmp_path / 'open_bench.yaml'
    path.write_text(yaml.safe_dump(params))
    return path


def test_the_open_bench_obeys_an_unsealed_controller_and_says_so(tmp_path, run_program,
                                                                 controllers):
    controllers('not-the-runs-token', 'example', *OPEN_BENCH)  # obeyed all the same
    done = external_run(run_program, tmp_path / 'run', '--json', params=open_bench(tmp_path))
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout)
    assert result['plant.accepted_commands'] == STEPS and result['command_seal'] == 'off'
    check = bag_tool(run_program, 'check', tmp_path / 'run')
    assert check.returncode == 0, check.stdout + check.stderr
    assert 'SKIP command integrity: not checked: seal off' in check.stdout


def test_the_open_bench_fails_a_run_with_a_second_command_publisher(tmp_path, run_program,
                                                                    controllers):
    both = [controllers('a', 'example', *OPEN_BENCH),
            controllers('b', 'second', *OPEN_BENCH)]
    deadline = time.monotonic() + START_TIMEOUT_S  # both up before the run: the plant
    while not all('instance' in c.output() for c in both):  # counts them from the graph
        assert time.monotonic() < deadline, [c.output() for c in both]
        time.sleep(0.1)
    # realtime, about 11 s: the plant's graph must learn of both before the run ends (a
    # lockstep run of 217 steps lasts under a second, and on a loaded machine the plant
    # sometimes discovered only one of them by then)
    done = external_run(run_program, tmp_path / 'run', '--mode', 'realtime', '--time-scale',
                        '100', params=open_bench(tmp_path))
    assert done.returncode == 4, done.stdout + done.stderr
    assert 'publishers on tether/tension_command at once' in done.stderr
    # the plant waited for the recorder by name, not for a count the two controllers made:
    # the bag holds the run from its first state
    for check in ('continuity', 'initial offset'):
        assert f'PASS {check}:' in done.stdout, done.stdout


def test_an_external_controller_declaring_a_rig_law_is_replayed_against_it(
        tmp_path, run_program, start_node):
    """The rig's own controller node started by hand (the stand-in for a port of one of the
    rig's laws named tether_controller): the recorder records its parameters and law, and
    bag check replays every command against it."""
    start_node('controller', CONFIG, '-p', f'pairing_token:={TOKEN}', '-p',
               'use_sim_time:=true')
    done = external_run(run_program, tmp_path / 'run', '--pairing-token', TOKEN)
    assert done.returncode == 0, done.stdout + done.stderr
    check = bag_tool(run_program, 'check', tmp_path / 'run')
    assert check.returncode == 0, check.stdout + check.stderr
    assert f'PASS controller replay: {STEPS + 1} commands recomputed bit for bit' \
        in check.stdout, check.stdout
    assert 'PASS law record:' in check.stdout
