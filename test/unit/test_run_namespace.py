"""``tether-hil run --namespace NAME``: what the nodes are given, and what is refused before
any node starts (no ROS: ``execute`` is replaced)."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tether_hil.cli import main
from tether_hil.rig import domain_lock
from tether_hil.rig import run as run_module

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'


@pytest.fixture
def started(monkeypatch, tmp_path):
    """The keyword arguments ``run`` would start its nodes with (none are started), on a
    lock folder of the test's own."""
    monkeypatch.setenv('TETHER_HIL_LOCK_DIR', str(tmp_path / 'locks'))
    calls = []

    def execute(*args, **kwargs):
        calls.append(kwargs)
        raise SystemExit(0)
    monkeypatch.setattr(run_module, 'execute', execute)
    return calls


def test_the_nodes_get_the_namespace_its_clock_and_full_names(tmp_path):
    assert run_module.namespace_args('/') == []
    assert run_module.namespace_args('/sat1') == [
        '-r', '__ns:=/sat1', '-r', '/clock:=clock', '-r', '/diagnostics:=diagnostics']
    args = run_module.node_args(Path('u.yaml'), Path('o.yaml'), '/sat1')
    assert args == ['--ros-args', '-r', '__ns:=/sat1', '-r', '/clock:=clock', '-r',
                    '/diagnostics:=diagnostics', '--params-file', 'u.yaml',
                    '--params-file', 'o.yaml']
    overrides = run_module.node_overrides(tmp_path / 'bag', 33)
    path = run_module.write_overrides(tmp_path / 'o.yaml', overrides, '/sat1')
    assert set(yaml.safe_load(path.read_text())) == {
        '/sat1/tether_plant', '/sat1/tether_controller', '/sat1/tether_recorder',
        '/sat1/tether_view'}


def test_run_passes_the_namespace_on(capsys, tmp_path, started):
    with pytest.raises(SystemExit):
        main(['run', '--namespace', 'sat1', '--orbits', '0.01', '--bag', str(tmp_path / 'b'),
              '--no-plot'])
    assert started[0]['namespace'] == '/sat1'
    assert 'in namespace /sat1' in capsys.readouterr().err
    assert not domain_lock.held_fds()  # released once its nodes are stopped


@pytest.mark.parametrize('name', ['9sat', 'sat-1', 'sat 1', 'a//b'])
def test_a_namespace_ros_refuses_is_refused(capsys, tmp_path, started, name):
    with pytest.raises(SystemExit) as exit_:
        main(['run', '--namespace', name, '--orbits', '0.01', '--bag', str(tmp_path / 'b')])
    assert exit_.value.code == 2 and not started
    assert 'a ROS namespace is names of letters, digits and _' in capsys.readouterr().err


def test_a_section_that_misses_the_namespace_is_refused_before_any_node(capsys, tmp_path,
                                                                        started):
    path = tmp_path / 'root_only.yaml'
    path.write_text(CONFIG.read_text().replace('/**/tether_plant:', 'tether_plant:'))
    code = main(['run', '--params-file', str(path), '--namespace', 'sat1', '--orbits', '0.01',
                 '--bag', str(tmp_path / 'b'), '--no-plot'])
    assert code == 2 and not started
    (line,) = capsys.readouterr().err.splitlines()
    assert line == (f"tether-hil: error: params file '{path}': section 'tether_plant' does "
                    'not reach node /sat1/tether_plant (namespace /sat1), which would run '
                    'without its values; name the section /**/tether_plant (any namespace) '
                    'or /sat1/tether_plant')


def test_a_section_that_would_beat_the_runs_own_value_is_refused(capsys, tmp_path, started):
    """rcl merges the run's ``/tether_plant`` overrides into the file's ``/tether_plant``, at
    its place: a later ``/**/tether_plant`` setting stop_after_steps would win over the run."""
    path = tmp_path / 'late.yaml'
    own = '/tether_plant:\n  ros__parameters:\n    fault_seed: 1\n'
    path.write_text(CONFIG.read_text() + own + '/*:\n  ros__parameters:\n    mode: realtime\n')
    code = main(['run', '--params-file', str(path), '--orbits', '0.01', '--bag',
                 str(tmp_path / 'b'), '--no-plot', '--mode', 'lockstep'])
    assert code == 2 and not started
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"tether-hil: error: params file '{path}': section '/*' sets mode "
                           'after section /tether_plant, into which rcl merges'), line
    path.write_text(CONFIG.read_text() + own + '/*:\n  ros__parameters:\n    mode: lockstep\n')
    with pytest.raises(SystemExit):  # the same value as the run's: nothing to beat
        main(['run', '--params-file', str(path), '--orbits', '0.01', '--bag',
              str(tmp_path / 'b'), '--no-plot', '--mode', 'lockstep'])
    assert started
