"""The tether-hil verbs: output keys, exit codes, refusals before work, the default case
(no rclpy: run's nodes are replaced by test doubles where a verb would start them)."""
import json
import math
import os
from pathlib import Path
from types import SimpleNamespace

import pytest

from tether_hil.cli import main

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_law_json_and_state_tension(capsys):
    code, out, _ = run(capsys, 'law', '--params-file', str(CONFIG / 'default.yaml'), '--json',
                       '--state', str(math.radians(5)), '0', '0', '0', '20000', '0')
    assert code == 0
    result = json.loads(out)
    assert result['lambda'] < 0.0
    assert result['predicted_decay_per_orbit'] == pytest.approx(40.0)
    # at phi = 5 deg the quadratic terms add to the nominal 40.03 N pull
    assert -100.0 < result['tension_N'] < -40.0
    assert result['tension_clamped'] is False


def test_simulate_default_case_meets_the_issue_targets(capsys):
    """Default case: 10 deg -> under 1.5 deg in 40 orbits, tension within 5..100 N."""
    code, out, _ = run(capsys, 'simulate', '--params-file', str(CONFIG / 'default.yaml'),
                       '--orbits', '40', '--json')
    assert code == 0
    s = json.loads(out)
    for key in ('lambda', 'predicted_decay_per_orbit', 'fitted_decay_per_orbit',
                'initial_amplitude_deg', 'final_amplitude_deg', 'tension_min_N',
                'tension_max_N', 'clamped_fraction'):
        assert key in s
    assert s['initial_amplitude_deg'] == pytest.approx(10.0, abs=1e-3)
    assert s['final_amplitude_deg'] < 1.5
    assert 5.0 <= s['tension_min_N'] and s['tension_max_N'] <= 100.0
    assert s['clamped_fraction'] == 0.0
    assert s['fitted_decay_per_orbit'] == pytest.approx(s['predicted_decay_per_orbit'],
                                                        rel=0.05)


def test_linear_baseline_barely_damps(capsys):
    code, out, err = run(capsys, 'simulate', '--params-file', str(CONFIG / 'linear.yaml'),
                         '--orbits', '40', '--json')
    assert code == 0, err
    assert json.loads(out)['final_amplitude_deg'] > 9.0


@pytest.mark.parametrize('ament_prefix', ['unset', 'installed'])
def test_runs_without_a_sourced_workspace(capsys, monkeypatch, tmp_path, ament_prefix):
    """Straight from a venv (AMENT_PREFIX_PATH unset) the tools find the installed default
    config and the message definitions a bag needs, as they do with the variable set."""
    if ament_prefix == 'unset':
        monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    code, out, _ = run(capsys, 'law', '--json')
    assert code == 0
    default = json.loads(out)
    _, out, _ = run(capsys, 'law', '--json', '--params-file', str(CONFIG / 'default.yaml'))
    assert default == json.loads(out)
    code, out, err = run(capsys, 'simulate', '--orbits', '0.01', '--bag', str(tmp_path / 'b'))
    assert code == 0, err
    assert (tmp_path / 'b' / 'metadata.yaml').is_file()


# --- issue 11: the CLI does what it says -------------------------------------------------

def write_params(tmp_path, text: str, name: str = 'p.yaml') -> Path:
    """config/default.yaml with ``text`` appended (extra node sections)."""
    path = tmp_path / name
    path.write_text((CONFIG / 'default.yaml').read_text() + '\n' + text)
    return path


def test_run_overrides_are_a_node_scoped_params_file_after_the_users(tmp_path):
    """-p would land under /** and lose to the file's node sections: the overrides go in a
    params file of their own, node by node, loaded after the user's."""
    import yaml

    from tether_hil.rig import run as run_module

    overrides = run_module.node_overrides(tmp_path / 'bag', 2172, 'realtime', 500.0, True)
    path = run_module.write_overrides(tmp_path / 'overrides.yaml', overrides)
    doc = yaml.safe_load(path.read_text())
    assert doc['/tether_plant']['ros__parameters'] == {
        'stop_after_steps': 2172, 'wait_for_subscribers': 2,
        'wait_for_nodes': ['tether_recorder'], 'mode': 'realtime', 'time_scale': 500.0}
    assert doc['/tether_recorder']['ros__parameters'] == {  # the bag records the run's mode
        'use_sim_time': True, 'mode': 'realtime', 'time_scale': 500.0,
        'bag_path': str(tmp_path / 'bag'), 'overwrite': True, 'discard_partial': False}
    assert doc['/tether_controller']['ros__parameters'] == {  # its own clock in realtime
        'use_sim_time': True, 'mode': 'realtime', 'time_scale': 500.0}
    user = tmp_path / 'user.yaml'
    args = run_module.node_args(user, path)
    assert args == ['--ros-args', '--params-file', str(user), '--params-file', str(path)]
    assert '-p' not in args


@pytest.fixture
def no_nodes(monkeypatch):
    """Fail the test if ``run`` gets as far as starting its nodes."""
    from tether_hil.rig import run as run_module

    def refuse(*args, **kwargs):
        raise AssertionError('the nodes were started')
    monkeypatch.setattr(run_module, 'execute', refuse)


def test_run_checks_the_recorder_section_before_starting(capsys, tmp_path, no_nodes):
    bad = write_params(tmp_path, 'tether_recorder:\n  ros__parameters:\n    bag_pth: x\n')
    code, out, err = run(capsys, 'run', '--params-file', str(bad), '--orbits', '0.1',
                         '--bag', str(tmp_path / 'b'), '--no-plot')
    assert code == 2 and out == ''
    assert err.startswith(f"tether-hil: error: params file '{bad}', line 32: node "
                          'tether_recorder: unknown parameter(s) bag_pth; did you mean '
                          'bag_path?'), err


def test_run_file_cannot_override_the_run_options(capsys, tmp_path, no_nodes):
    """The recorder section's bag_path and overwrite do not decide what run writes: a bag
    path the options name is checked, not the file's."""
    taken = tmp_path / 'taken'
    taken.mkdir()
    (taken / 'other.txt').write_text('not a bag')
    path = write_params(tmp_path, 'tether_recorder:\n  ros__parameters:\n'
                        f'    bag_path: {tmp_path / "elsewhere"}\n    overwrite: true\n')
    code, _, err = run(capsys, 'run', '--params-file', str(path), '--orbits', '0.1',
                       '--bag', str(taken), '--no-plot')
    assert code == 2 and 'exists and is not empty' in err, err


@pytest.mark.parametrize('orbits, says', [
    ('1e9', 'orbits = 1e+09: must be at most 9206.11 (10,000,000 control periods of 5 s'),
    ('1e-9', 'orbits = 1e-09: must be at least 0.00184 (2 control periods of 5 s'),
])
def test_run_refuses_orbits_out_of_bounds_before_the_nodes(capsys, tmp_path, no_nodes,
                                                           orbits, says):
    code, out, err = run(capsys, 'run', '--orbits', orbits, '--bag', str(tmp_path / 'b'))
    assert code == 2 and out == ''
    assert err.startswith(f'tether-hil: error: {says}'), err
    assert len(err.splitlines()) == 1
    code, _, err = run(capsys, 'simulate', '--orbits', orbits)
    assert code == 2 and says in err


def test_run_refuses_a_time_scale_its_lockstep_plant_would_ignore(capsys, tmp_path, no_nodes):
    """default.yaml runs lockstep: --time-scale alone would be dropped in silence."""
    code, out, err = run(capsys, 'run', '--orbits', '0.1', '--time-scale', '500',
                         '--bag', str(tmp_path / 'b'), '--no-plot')
    assert code == 2 and out == ''
    assert err == ('tether-hil: error: --time-scale 500: only realtime mode has a time scale, '
                   'and the plant runs lockstep (pass --mode realtime)\n'), err
    assert not (tmp_path / 'b').exists()


def test_run_refuses_plot_and_no_plot_together(capsys, tmp_path, no_nodes):
    with pytest.raises(SystemExit) as stop:
        main(['run', '--orbits', '0.1', '--bag', str(tmp_path / 'b'),
              '--plot', str(tmp_path / 'p.png'), '--no-plot'])
    assert stop.value.code == 2
    assert 'argument --no-plot: not allowed with argument --plot' in capsys.readouterr().err


def test_run_names_a_failed_node_in_one_readable_line(capsys, tmp_path, monkeypatch):
    from tether_hil.rig import run as run_module

    monkeypatch.setattr(run_module, 'execute', lambda *args, **kwargs: run_module.RunOutcome(
        False, 'plant exited with status 1:\n[ERROR] integration stopped', 7.25,
        {'plant': 1, 'controller': 0, 'recorder': 0}))
    code, _, err = run(capsys, 'run', '--orbits', '0.1', '--bag', str(tmp_path / 'b'),
                       '--no-plot')
    assert code == 3  # a node failed (and the fake run left no bag)
    assert 'run: plant exited with status 1 after 7.2 s; exit codes plant 1, controller 0, ' \
        'recorder 0\n' in err, err


def test_run_says_its_domain_and_takes_domain_id(capsys, tmp_path, monkeypatch):
    from tether_hil.rig import run as run_module

    seen = {}

    def fake_execute(*args, **kwargs):
        seen.update(kwargs)
        raise KeyboardInterrupt  # stop here: only the start-up is under test
    monkeypatch.setattr(run_module, 'execute', fake_execute)
    code, _, err = run(capsys, 'run', '--orbits', '0.1', '--bag', str(tmp_path / 'b'),
                       '--domain-id', '42')
    assert code == 130
    assert seen['domain_id'] == 42
    assert 'on ROS_DOMAIN_ID 42' in err
    with pytest.raises(SystemExit):
        main(['run', '--domain-id', '300'])
    assert "'300' must be an integer in 0..232" in capsys.readouterr().err


def read_only_folder(tmp_path: Path) -> Path:
    """A folder this process cannot create files in (root ignores modes: /sys)."""
    folder = tmp_path / 'ro'
    folder.mkdir()
    folder.chmod(0o555)
    try:
        (folder / 'probe').touch()
    except OSError:
        return folder
    (folder / 'probe').unlink()
    return Path('/sys')


@pytest.mark.parametrize('where', ['missing', 'read-only'])
@pytest.mark.parametrize('argv, option', [
    (['compare', '--orbits', '1', '-o', '{}/c.png'], '-o'),
    (['roa', '--samples', '4', '--orbits', '1', '-o', '{}/r.png'], '-o'),
    (['tune', '--max-offset-deg', '10', '-o', '{}/t.yaml'], '-o'),
    (['robustness', '--orbits', '1', '-o', '{}/r.md'], '-o'),
    (['simulate', '--orbits', '1', '--bag', '{}/b'], '--bag'),
    (['run', '--orbits', '1', '--bag', '{}/b'], '--bag'),
    (['run', '--orbits', '1', '--bag', '@/b', '--plot', '{}/p.png'], '--plot'),
    (['bag', 'plot', '@', '-o', '{}/p.png'], '-o'),
    (['campaign', str(CONFIG / 'campaigns' / 'default.yaml'), '-o', '{}/out'], '-o'),
], ids=lambda v: v[0] if isinstance(v, list) else None)
def test_output_paths_are_checked_before_the_work(capsys, tmp_path, monkeypatch, no_nodes,
                                                  argv, option, where):
    import importlib

    def no_work(*args, **kwargs):
        raise AssertionError('the work started')
    modules = [importlib.import_module(f'tether_hil.{name}')  # all imported, then patched
               for name in ('offline.loop', 'analysis.robustness', 'analysis.compare',
                            'analysis.tune', 'analysis.roa', 'analysis.campaign.run')]
    for module in modules:  # every way to start the work
        for attr in ('simulate', 'run_batch', 'estimate'):
            if hasattr(module, attr):
                monkeypatch.setattr(module, attr, no_work)
    folder = tmp_path / 'missing' / 'dir' if where == 'missing' else read_only_folder(tmp_path)
    argv = [a.replace('{}', str(folder)).replace('@', str(tmp_path)) for a in argv]
    code, out, err = run(capsys, *argv)
    assert code == 2, err
    assert err.startswith(f'tether-hil: error: {option}: '), err
    assert len(err.splitlines()) == 1
    assert ('does not exist' if where == 'missing' else 'cannot write in') in err


def test_tune_refuses_an_existing_output_without_overwrite(capsys, tmp_path):
    existing = tmp_path / 'tuned.yaml'
    existing.write_text('keep me')
    code, _, err = run(capsys, 'tune', '--max-offset-deg', '10', '-o', str(existing))
    assert code == 2 and f'{existing} exists; pass --overwrite' in err
    assert existing.read_text() == 'keep me'


def test_only_the_projects_errors_exit_2(capsys, monkeypatch):
    """A ValueError that is not the project's own is a bug: it keeps its traceback."""
    import tether_hil.commands.law as law_verb

    def broken(args):
        raise ValueError('a bug')
    monkeypatch.setattr(law_verb, 'main', broken)
    with pytest.raises(ValueError, match='a bug'):
        main(['law'])


def test_a_reader_that_stops_early_gets_no_traceback():
    """``tether-hil ... | head``: the pipe closes under a long output."""
    import subprocess
    import sys

    code = ('import sys; import tether_hil.commands.law as verb; from tether_hil.cli import main; '
            'verb.main = lambda args: print("x" * 10 ** 6) or 0; sys.exit(main(["law"]))')
    popen = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    popen.stdout.close()  # the reader has gone before the first line
    _, err = popen.communicate(timeout=120)
    assert popen.returncode == 141, err
    assert err == b''


def test_law_state_is_what_the_controller_sends_fail_safe_included(capsys):
    """phi = 1.6 rad is past the 85 deg singular limit: the controller sends the nominal
    tension -m u, not the clamped -100 N of the bare law; -1.2e-05 is a number."""
    code, out, err = run(capsys, 'law', '--json', '--state', '1.6', '-1.2e-05', '0', '0',
                         '20000', '-1e-3')
    assert code == 0, err
    result = json.loads(out)
    assert result['tension_N'] == pytest.approx(-40.03, abs=0.01)
    assert result['tension_N'] == result['nominal_tension_N']
    assert 'singular limit' in result['fail_safe']
    assert result['state']['omega_phi'] == -1.2e-05
    code, out, _ = run(capsys, 'law', '--json', '--state', str(math.radians(5)), '0', '0', '0',
                       '20000', '0')
    assert json.loads(out)['fail_safe'] is None


def test_law_text_spells_an_absent_fail_safe_as_json_does(capsys):
    code, out, _ = run(capsys, 'law', '--state', str(math.radians(5)), '0', '0', '0', '20000',
                       '0')
    assert code == 0
    lines = {line.split()[0]: line.split(None, 1)[1] for line in out.splitlines()[1:]}
    assert lines['fail_safe'] == 'null' and lines['tension_clamped'] == 'False'
    assert 'None' not in out


def test_messages_show_numbers_not_numpy_reprs():
    import numpy as np

    from tether_sim.model import check_state

    with pytest.raises(ValueError) as err:
        check_state(np.array([0.1, 0.0, 0.0, 0.0, -5.0, 0.0]))
    assert 'length = -5.0 m' in str(err.value) and 'np.' not in str(err.value)
    with pytest.raises(ValueError) as err:
        check_state(np.array([0.1, np.nan, 0.0, 0.0, 1.0, 0.0]))
    assert 'omega_phi = nan is not finite' in str(err.value)


def test_scheduled_summary_names_what_its_numbers_are(capsys):
    # 1.5 orbits from 10 deg stay above the knee (0.75 deg), where the slope is not that
    code, out, err = run(capsys, 'simulate', '--params-file', str(CONFIG / 'scheduled.yaml'),
                         '--orbits', '1.5', '--json')
    assert code == 0, err
    s = json.loads(out)
    assert not {'predicted_decay_per_orbit', 'fitted_decay_per_orbit',
                'fitted_over_predicted'} & set(s)
    assert s['predicted_decay_per_orbit_below_knee'] > 10 * s[
        'fitted_mean_slope_of_inverse_A2_per_orbit']
    assert s['fitted_over_predicted_schedule_clock'] == pytest.approx(1.0, abs=0.1)


def test_tuned_config_does_not_warn_when_its_prediction_holds(capsys):
    code, out, err = run(capsys, 'simulate', '--params-file', str(CONFIG / 'tuned.yaml'),
                         '--orbits', '10', '--json')
    assert code == 0, err
    s = json.loads(out)
    assert s['clamped_fraction'] == 0.0
    assert s['fitted_over_predicted'] == pytest.approx(1.0, abs=0.1)
    assert 'warning' not in err, err


def test_robustness_json_is_json_and_lost_rows_show_dashes(capsys):
    from tether_hil.analysis.robustness import Row, markdown

    code, out, err = run(capsys, 'robustness', '--orbits', '3', '--json')
    assert code == 0, err
    result = json.loads(out)
    assert result['rows'][0]['case'] == 'no fault'
    assert result['rows'][0]['station_kept'] is True
    lost = Row('actuator lag tau = 300 s', False, None, None, False, 40.0, 900.0, None, 10.0,
               3.0, 5.0, 100.0, 0.98)
    line = markdown([lost], 40.0, 2.0, 'p.yaml').splitlines()[-1]
    assert line.startswith('| actuator lag tau = 300 s | no, in-plane lost | - | - | - | ')


@pytest.mark.parametrize('target', ['-1', '0', '90'])
def test_robustness_refuses_a_target_no_amplitude_can_cross(capsys, monkeypatch, target):
    import tether_hil.analysis.robustness as module

    def no_work(*args, **kwargs):
        raise AssertionError('the work started')
    monkeypatch.setattr(module, 'simulate', no_work)
    code, out, err = run(capsys, 'robustness', '--orbits', '1', '--target-deg', target)
    assert code == 2 and out == ''
    assert err == (f'tether-hil: error: target_deg = {float(target)!r}: must be in (0, 85) '
                   'deg\n'), err


def test_robustness_rows_drop_the_numbers_of_a_lost_in_plane_loop():
    import dataclasses

    from tether_controller.law import derive
    from tether_controller.params import load_controller_config
    from tether_hil.analysis.robustness import row
    from tether_hil.offline.loop import simulate, steps_for_orbits
    from tether_sim.params import load_plant_config

    plant = load_plant_config(CONFIG / 'default.yaml')
    law = derive(load_controller_config(CONFIG / 'default.yaml'))
    off = dataclasses.replace(plant, initial_offset=(0.01, 0.0, 0.5, 0.0, 0.0, 0.0))
    traj = simulate(off, law, steps_for_orbits(off, 1.5))  # theta~ 29 deg: not yet held
    r = row('far in-plane', traj, law, None, 2.0)
    assert not r.station_kept
    assert (r.fitted_decay_per_orbit, r.slowdown, r.orbits_to_target) == (None, None, None)


def test_run_progress_shows_steps_orbits_and_eta_on_a_terminal_and_off_it():
    """On a terminal the line is redrawn; off one (a log) a line every 10 s (it used to
    print nothing for the whole run)."""
    import io

    from tether_hil.rig.run import run_progress

    class Tty(io.StringIO):
        def isatty(self):
            return True
    tty = Tty()
    show = run_progress(1000, 100.0, tty)
    show(1.0, None)
    show(2.0, 0)
    show(4.0, 500)
    last = tty.getvalue().split('\r')[-1]
    assert '500/1000 steps, 5.00/10.00 orbits' in last and 'ETA 2 s' in last
    log = io.StringIO()
    show = run_progress(1000, 100.0, log)
    for wall_s, step in ((0.0, None), (1.0, 0), (5.0, 100), (11.0, 500), (13.0, 600),
                         (22.0, 900)):
        show(wall_s, step)
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and '\r' not in log.getvalue()
    assert lines[0].startswith('run:  50.0 % (500/1000 steps, 5.00/10.00 orbits), ETA 10 s')
    assert '900/1000' in lines[1]


def test_recorded_progress_follows_a_growing_bag(capsys, tmp_path):
    """The run's stall detector: the step of the last state in the bag, read incrementally,
    also from a file cut in the middle of a record."""
    from tether_hil.rig.run import RecordedProgress

    code, _, err = run(capsys, 'simulate', '--orbits', '0.1', '--bag', str(tmp_path / 'b'))
    assert code == 0, err
    mcap = next((tmp_path / 'b').glob('*.mcap'))
    data = mcap.read_bytes()
    growing = tmp_path / 'g'
    growing.mkdir()
    partial = growing / mcap.name
    partial.write_bytes(data[:len(data) // 3])
    progress = RecordedProgress(growing, 5.0)
    early = progress.poll()
    assert early is None or 0 <= early < 109
    partial.write_bytes(data)
    assert progress.poll() == 109  # round(0.1 orbits / 5 s)
    whole = RecordedProgress(tmp_path / 'w', 5.0)  # a whole bag appears at once
    (tmp_path / 'w').mkdir()
    (tmp_path / 'w' / mcap.name).write_bytes(data)
    assert whole.poll() == 109


def test_recorded_progress_ignores_a_stale_partial_bag_and_follows_its_replacement(
        capsys, tmp_path):
    """``run --overwrite`` after a killed recorder: the staging folder still holds that
    recorder's partial bag until the new recorder deletes it and starts its own file. The
    progress and the stall detector follow the new file from its start (they read the old
    one's step, then the new file from the old one's offset: garbage, a MemoryError)."""
    from tether_hil.rig.run import RecordedProgress

    bags = {}
    for name, orbits in (('old', '0.1'), ('new', '0.3')):
        code, _, err = run(capsys, 'simulate', '--orbits', orbits, '--bag', str(tmp_path / name))
        assert code == 0, err
        bags[name] = next((tmp_path / name).glob('*.mcap')).read_bytes()
    staging = tmp_path / 'staging'
    staging.mkdir()
    partial = staging / 'bag_0.mcap'
    partial.write_bytes(bags['old'])
    progress = RecordedProgress(staging, 5.0)
    assert progress.poll() is None  # the killed recorder's bag is not this run's progress
    partial.unlink()
    assert progress.poll() is None
    partial.write_bytes(bags['new'][:len(bags['new']) // 2])
    half = progress.poll()
    assert half is None or 0 <= half < 326
    partial.unlink()  # replaced again (a new inode, maybe the same number)
    partial.write_bytes(bags['new'])
    assert progress.poll() == 326  # round(0.3 orbits / 5 s)


def test_run_report_values_are_typed():
    from tether_hil.analysis.replay.diagnostics import typed_value

    assert [typed_value(v) for v in ('False', 'True', '2172', '-598600.08', 'nan', 'lockstep')
            ][:4] == [False, True, 2172, -598600.08]
    assert math.isnan(typed_value('nan')) and typed_value('lockstep') == 'lockstep'


def test_a_run_of_the_requested_2_orbits_gets_its_decay_checked(capsys, tmp_path):
    """2 orbits are 2172 steps of 5 s, 1.9995 orbits: the decay check needs 2 orbits' steps,
    not 2.000 orbits of time."""
    code, _, err = run(capsys, 'simulate', '--orbits', '2', '--bag', str(tmp_path / 'b'))
    assert code == 0, err
    code, out, err = run(capsys, 'bag', 'check', str(tmp_path / 'b'))
    assert code == 0, out + err
    decay = [line for line in out.splitlines() if ' decay' in line]
    assert decay and 'not checked' not in decay[0] and 'fitted' in decay[0], out
    code, _, err = run(capsys, 'simulate', '--orbits', '1.99', '--bag', str(tmp_path / 'c'))
    assert code == 0, err
    _, out, _ = run(capsys, 'bag', 'check', str(tmp_path / 'c'))
    assert 'not checked: 2162 steps (1.99 orbits) recorded, fewer than the 2172 of 2 orbits' \
        in out


class FakeClock:
    """time.monotonic and time.sleep of the run module, without waiting."""

    def __init__(self):
        self.now = 0.0

    def monotonic(self):
        return self.now

    def sleep(self, seconds):
        self.now += seconds


class FakeChild:
    """A supervised node that finishes (status 0, after its last line) at ``ends_at`` fake
    seconds, or never."""

    def __init__(self, name, clock, ends_at):
        from tether_hil.rig import run as run_module

        self.name, self.clock, self.ends_at = name, clock, ends_at
        self.pid = os.getpid()  # a running process for /proc
        self.last_line = f'1000 {run_module.FINISHED_MARK}'

    def exited(self):
        return 0 if self.clock.now >= self.ends_at else None

    def output(self):
        return self.last_line if self.exited() == 0 else ''

    def tail(self, lines=12):
        return self.output()

    def cause(self):
        return ''


@pytest.mark.parametrize('rate, stalls_at, ok', [
    (5.0, None, True),  # 5 steps/s: 40x slower than the old 200 steps/s deadline assumed
    (5.0, 400, False),  # the loop stands still after step 400
])
def test_the_run_is_judged_by_its_progress_not_a_fixed_rate(tmp_path, monkeypatch, rate,
                                                            stalls_at, ok):
    from tether_hil.rig import run as run_module

    clock = FakeClock()
    steps = 1000
    monkeypatch.setattr(run_module.time, 'monotonic', clock.monotonic)
    monkeypatch.setattr(run_module.time, 'sleep', clock.sleep)
    procs = [FakeChild('recorder', clock, math.inf), FakeChild('controller', clock, math.inf),
             FakeChild('plant', clock, 10.0 + steps / rate)]

    class Recorded:
        def poll(self):
            if clock.now < 10.0:
                return None  # start-up
            step = min(steps, int((clock.now - 10.0) * rate))
            return step if stalls_at is None else min(step, stalls_at)
    ok_, reason = run_module.watch(procs, Recorded(), 0.0, run_module.STALL_S, None)
    outcome = SimpleNamespace(ok=ok_, reason=reason, wall_s=clock.now)
    assert outcome.ok is ok, outcome.reason
    if ok:
        assert outcome.reason == 'plant finished' and outcome.wall_s > steps / 200.0 + 60.0
    else:
        assert outcome.reason.startswith('no progress for 30 s (no new state recorded after '
                                         'step 400): a node hangs'), outcome.reason


@pytest.mark.parametrize('args, says', [
    (('--pair-timeout', '5'), '--pair-timeout: only --controller external waits'),
    (('--controller', 'external', '--pair-timeout', '0'), '--pair-timeout 0: must be > 0 s'),
])
def test_run_refuses_a_pairing_option_it_cannot_use(capsys, tmp_path, no_nodes, args, says):
    code, out, err = run(capsys, 'run', '--orbits', '0.1', '--bag', str(tmp_path / 'b'),
                         '--no-plot', *args)
    assert code == 2 and out == ''
    assert err.startswith(f'tether-hil: error: {says}'), err


def test_run_refuses_a_pairing_token_a_params_file_would_change(capsys, tmp_path, no_nodes):
    with pytest.raises(SystemExit) as stop:  # argparse's usage error
        run(capsys, 'run', '--pairing-token', '123', '--bag', str(tmp_path / 'b'))
    assert stop.value.code == 2 and 'starting with a letter' in capsys.readouterr().err


def test_an_external_run_starts_no_controller_and_gives_the_plant_the_token(tmp_path):
    from tether_hil.rig import run as run_module

    assert [name for name, _ in run_module.run_nodes(controller='external')] \
        == ['recorder', 'plant']
    assert [name for name, _ in run_module.run_nodes(True, 'in-process', 'external')] \
        == ['view', 'plant']
    assert [name for name, _ in run_module.run_nodes()] == ['recorder', 'controller', 'plant']
    plant = run_module.node_overrides(tmp_path / 'bag', 10, pairing_token='run-x',
                                      controller='external')['tether_plant']
    assert plant['pairing_token'] == 'run-x' and plant['controller'] == 'external'
