"""The bag of ``tether-hil optimal``: its commands are a stored profile, which ``bag check``
replays bit for bit (its re-simulation: within the plant tolerance); a tampered profile
fails it (the short problem of test/unit/test_optimal.py, through the CLI)."""
import contextlib
import dataclasses
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tether_hil import bag
from tether_hil.analysis.replay.checks import check_bag, check_profile
from tether_hil.analysis.replay.record import configs, load_run
from tether_hil.cli import main

CONFIG = Path(__file__).resolve().parents[2] / 'config'


@pytest.fixture(scope='module')
def optimal_run(tmp_path_factory):
    """(the --json output, the bag) of the short problem."""
    folder = tmp_path_factory.mktemp('optimal')
    text = (CONFIG / 'default.yaml').read_text()
    text = text.replace('control_period: 5.0', 'control_period: 20.0').replace(
        '[0.17453292519943295,', f'[{math.radians(3.0)!r},')
    params = folder / 'short.yaml'
    params.write_text(text)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(['optimal', '--params-file', str(params), '--target-deg', '2',
                     '--guesses', '1', '--max-orbits', '0.4', '--json',
                     '--bag', str(folder / 'bag')])
    assert code == 0
    return json.loads(out.getvalue()), folder / 'bag'


def test_json_keys(optimal_run):
    result, directory = optimal_run
    for key in ('orbits_to_target', 'claimed_orbits', 'claim_met', 'theta_max_deg',
                'length_min_fraction', 'length_max_fraction', 'tension_min_N',
                'tension_max_N', 'switches_per_orbit', 'solver_status', 'guesses',
                'guesses_converged', 'guesses_best_terminal_amplitude_deg',
                'guesses_worst_terminal_amplitude_deg', 'search', 'spread', 'solve_seconds'):
        assert key in result
    assert result['claim_met'] is True and result['orbits_to_target'] > 0.0
    assert result['bag'] == str(directory)


def test_the_bag_of_the_optimal_run_passes_bag_check(optimal_run):
    result, directory = optimal_run
    report = check_bag(directory)
    assert report.ok, [f.line() for f in report.findings if not f.ok]
    found = {f.check: f for f in report.findings}
    assert found['profile replay'].status == 'PASS'
    assert 'controller replay' not in found
    assert bag.info(directory)['profile']['orbits_to_target'] == result['orbits_to_target']


def test_a_tampered_profile_fails_bag_check(optimal_run, rewrite, tmp_path):
    _, directory = optimal_run

    def tamper(records):
        profile = dict(records[bag.PROFILE_RECORD])
        tensions = json.loads(profile['tensions_N'])
        tensions[5] = float(np.nextafter(tensions[5], 0.0))  # one ulp
        profile['tensions_N'] = json.dumps(tensions)
        return dict(records, **{bag.PROFILE_RECORD: profile})

    report = check_bag(rewrite(directory, tmp_path / 'forged', edit_metadata=tamper))
    failed = {f.check: f.detail for f in report.findings if not f.ok}
    assert list(failed) == ['profile replay']
    assert '1 of' in failed['profile replay'] and 'differ from the stored profile' \
        in failed['profile replay']


def test_an_edited_profile_record_fails_to_read(optimal_run, tmp_path):
    _, directory = optimal_run
    copy = tmp_path / 'edited'
    copy.mkdir()
    for path in directory.iterdir():
        (copy / path.name).write_bytes(path.read_bytes())
    mcap = next(copy.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    at = data.index(b'"tether-hil optimal"')  # the profile record, outside the chunks
    data[at + 1:at + 7] = b'TETHER'
    mcap.write_bytes(bytes(data))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(['bag', 'check', str(copy)])
    assert code == 1
    assert 'edited or corrupt' in err.getvalue()


def test_the_re_simulation_is_held_to_the_plant_tolerance(optimal_run):
    """Bit for bit here; another libm (glibc's FMA sin/cos) may move the last bits, which
    pass within PLANT_TOLERANCE of the state's scale and are reported; more fails."""
    _, directory = optimal_run
    run = load_run(directory)
    plant, _ = configs(run)
    assert check_profile(run, plant, plant.step_ns).detail.endswith('recorded run, bit for bit')
    states = run.states.shape[0]

    def nudged(value: float):
        truth = run.true_states.copy()
        truth[7, 4] = value
        return check_profile(dataclasses.replace(run, true_states=truth), plant, plant.step_ns)

    length = run.true_states[7, 4]
    close = nudged(float(np.nextafter(length, np.inf)))
    assert close.status == 'PASS'
    assert f'recorded run, 1 of {states} states differ in the last bits, worst deviation ' \
        in close.detail and 'bag made on: ' in close.detail
    far = nudged(length + 1e-8 * plant.system.nominal_length)
    assert far.status == 'FAIL'
    assert 'state 7 lies 1e-08 (of the state scale) from the recorded one; tolerance 1e-09' \
        in far.detail


def test_simulate_takes_the_optimum_of_a_bag_as_its_bound(optimal_run, capsys):
    result, directory = optimal_run
    params = directory.parent / 'short.yaml'
    assert main(['simulate', '--params-file', str(params), '--orbits', '0.5', '--json',
                 '--optimal', str(directory)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s['optimal_orbits'] == result['orbits_to_target']
    assert 'ratio_to_optimal' in s and 'orbits_to_target' in s
