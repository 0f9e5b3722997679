"""Namespaces: a node in one reads the shipped sections as the tools do, refuses a section
that misses it, and two rigs in one domain keep their messages (their clocks too) apart."""
from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from tether_hil.analysis.replay.record import run_from_bag
from tether_hil.bag import info, read_bag
from tether_hil.rig.node_params import NODE_SPECS
from tether_hil.rig.run import namespace_args
from tether_rig.names import CONTROLLER_NODE
from tether_rig.params import node_values, read_params_file, resolve

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
UP_TIMEOUT_S = 60.0  # start-up to the parameter services on a loaded machine
EXIT_TIMEOUT_S = 60.0
ORBITS = 0.03  # 33 lockstep steps
RUN_TIMEOUT_S = 240.0  # two runs at once on 2 loaded cores


def test_a_namespaced_node_reads_its_sections_as_the_tools_do(driver, start_node, tmp_path):
    """The shipped /**/tether_controller, a /*/ one (one level: /sat1) and a root-only one
    after them, read by a real node in /sat1 and by the tools' reader alike."""
    path = tmp_path / 'p.yaml'
    path.write_text(CONFIG.read_text() + '/*/tether_controller:\n  ros__parameters:\n'
                    '    decay_per_orbit: 55.0\ntether_controller:\n  ros__parameters:\n'
                    '    m_bar: 3.0\n')
    start_node('controller', path, *namespace_args('/sat1'))
    names = [s.name for s in NODE_SPECS[CONTROLLER_NODE]]
    got = resolve(NODE_SPECS[CONTROLLER_NODE],
                  driver.get_parameters('/sat1/tether_controller', names, UP_TIMEOUT_S), 'node')
    expected = node_values(read_params_file(path), CONTROLLER_NODE, NODE_SPECS[CONTROLLER_NODE],
                           namespace='/sat1')
    assert got == expected
    assert (got['decay_per_orbit'], got['m_bar'], got['closed_loop_poles']) == (
        55.0, 0.0, [-1.0, -1.5, -2.0, -2.5])


def test_a_section_that_misses_the_nodes_namespace_is_refused(start_node, tmp_path):
    """Also in a file that configures a node of another project (which the tools refuse,
    and a node leaves to rcl)."""
    path = tmp_path / 'root_only.yaml'
    path.write_text(CONFIG.read_text().replace('/**/tether_controller:', 'tether_controller:')
                    + '/camera/driver:\n  ros__parameters:\n    fps: 30\n')
    process = start_node('controller', path, *namespace_args('/sat1'))
    assert process.wait(EXIT_TIMEOUT_S) == 2, process.output()
    assert (f"params file '{path}': section 'tether_controller' does not reach node "
            '/sat1/tether_controller (namespace /sat1)') in process.output()
    assert 'Traceback' not in process.output()


def test_a_namespaced_node_on_the_global_clock_says_how_to_remap_it(start_node):
    process = start_node('controller', CONFIG, '-r', '__ns:=/sat1')
    deadline = time.monotonic() + UP_TIMEOUT_S
    while 'stay global' not in process.output():
        assert time.monotonic() < deadline and process.running(), process.output()
        time.sleep(0.1)
    assert ('namespace /sat1, but /clock and /diagnostics stay global: another rig in this '
            'domain would share them; add -r /clock:=clock -r /diagnostics:=diagnostics'
            ) in process.output()


def test_two_rigs_in_one_domain_each_record_only_their_own(tmp_path, run_program):
    """sat1 and sat2 on the same ROS_DOMAIN_ID at once: each bag passes its checks (the
    runs exit 0) and holds only its rig's topics, one clock per state (none of the other's).
    """
    domain = os.environ['ROS_DOMAIN_ID']

    def run(name: str):
        return run_program([sys.executable, '-m', 'tether_hil.cli', 'run', '--namespace', name,
                            '--domain-id', domain, '--orbits', str(ORBITS), '--bag',
                            str(tmp_path / name), '--no-plot', '--json'], RUN_TIMEOUT_S)

    with ThreadPoolExecutor(2) as pool:
        done = dict(zip(('sat1', 'sat2'), pool.map(run, ('sat1', 'sat2'))))
    for name, result in done.items():
        assert result.returncode == 0, result.stdout + result.stderr
        assert json.loads(result.stdout)['namespace'] == f'/{name}'
        bag = read_bag(tmp_path / name)
        assert {t for t in bag.topics} == {f'/{name}/{t}' for t in (
            'clock', 'diagnostics', 'tether/state', 'tether/state_true',
            'tether/tension_command')}, name
        states = run_from_bag(bag).state_stamps_ns  # re-sends of a state dropped
        assert bag.topics[f'/{name}/clock'].message_count == len(states)  # its own clock
        clock = [m.log_time_ns for m in bag.messages if m.topic == f'/{name}/clock']
        assert clock == sorted(clock), name  # no other rig's clock jumping back
        assert info(tmp_path / name)['namespace'] == f'/{name}'
