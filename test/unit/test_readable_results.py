"""Issue 27, "results a person would rather read": the CLI's small consistencies, honest
labels, progress lines, config names instead of machine paths, tune's edge of range."""
from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path

import pytest

from tether_hil.cli import build_parser, main

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize('argv', [['simulate', '--orbit', '2'],
                                  ['bag', 'plot', 'b', '-o', 'x.png', '--over']])
def test_option_abbreviations_are_refused(capsys, argv):
    """``--orbit 2`` was silently taken as ``--orbits 2``."""
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(argv)
    assert stop.value.code == 2
    assert 'unrecognized arguments' in capsys.readouterr().err


def test_simulate_runs_ten_orbits_by_default_as_run_does():
    parser = build_parser()
    assert parser.parse_args(['simulate']).orbits == 10.0
    assert parser.parse_args(['run']).orbits == 10.0


def test_compare_help_lists_every_law_it_runs():
    from tether_hil.analysis.compare import comparison_configs
    from tether_controller.params import load_controller_config

    from tether_hil.commands import compare

    for law in comparison_configs(load_controller_config(CONFIG / 'default.yaml'), None):
        assert law in compare.HELP


def test_bag_plot_refuses_an_existing_png_without_overwrite(capsys, tmp_path):
    png = tmp_path / 'p.png'
    png.write_bytes(b'mine')
    code, out, err = run(capsys, 'bag', 'plot', str(tmp_path / 'no_bag'), '-o', str(png))
    assert code == 2 and out == ''
    assert f'-o: {png} exists; pass --overwrite to replace it' in err
    assert png.read_bytes() == b'mine'


def test_a_pump_summary_carries_no_centre_manifold_prediction(capsys):
    """pump's lambda is its linear part's: a fitted/predicted ratio of 1573 against it read
    as a result. Its summary has none of those keys; centre_manifold's keeps them."""
    code, out, err = run(capsys, 'simulate', '--params-file', str(CONFIG / 'pump.yaml'),
                         '--orbits', '0.5', '--json')
    assert code == 0, err
    pump = json.loads(out)
    assert pump['law'] == 'pump' and 'fitted_decay_per_orbit' in pump
    assert not {'lambda', 'predicted_decay_per_orbit', 'fitted_over_predicted'} & set(pump)
    code, out, err = run(capsys, 'simulate', '--orbits', '0.5', '--json')
    assert {'lambda', 'predicted_decay_per_orbit', 'fitted_over_predicted'} <= set(
        json.loads(out))


def test_outputs_name_the_installed_config_without_a_machine_path():
    from tether_hil.commands.common import config_label, default_params_file

    installed = default_params_file()
    assert installed.is_absolute()
    assert config_label(installed) == 'config/default.yaml'
    assert config_label(CONFIG / 'pump.yaml') == 'config/pump.yaml'  # the source tree's


def test_simulate_title_names_the_config_not_its_path(capsys):
    code, out, err = run(capsys, 'simulate', '--orbits', '0.2')
    assert code == 0, err
    assert out.splitlines()[0] == 'closed loop from config/default.yaml'


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_off_a_terminal_is_a_line_at_most_every_10_s():
    from tether_hil.present.progress import progress_line

    now = [0.0]
    log = io.StringIO()
    show = progress_line('x: runs', 'tasks', log, clock=lambda: now[0])
    for t, done in ((0.0, 0), (3.0, 10), (9.9, 30), (10.0, 40), (15.0, 60), (20.5, 100)):
        now[0] = t
        show(done, 100)
    assert log.getvalue().splitlines() == [
        'x: runs:  40.0 % (40/100 tasks), ETA 15 s',
        'x: runs: 100.0 % (100/100 tasks), ETA 0 s']


def test_progress_on_a_terminal_redraws_with_an_eta():
    from tether_hil.present.progress import progress_line

    now = [0.0]
    tty = Tty()
    show = progress_line('simulate', 'steps', tty, clock=lambda: now[0])
    for t, done in ((0.0, 0), (1.0, 50), (2.0, 100)):
        now[0] = t
        show(done, 400)
    assert tty.getvalue().split('\r')[-1].strip() == 'simulate:  25.0 % (100/400 steps), ETA 6 s'


def test_optimal_says_what_it_does_before_the_first_solve(monkeypatch):
    """``optimal`` used to say nothing for a minute (the transcription, the first solve)."""
    from tether_hil.analysis import optimal
    from tether_sim.params import load_plant_config

    lines: list[str] = []

    def stop(*args):
        raise RuntimeError('stopped here')
    monkeypatch.setattr(optimal, 'Transcription', stop)
    with pytest.raises(RuntimeError, match='stopped here'):
        optimal.time_optimal(load_plant_config(CONFIG / 'default.yaml'), report=lines.append)
    assert lines and 'transcribing' in lines[0]


def test_optimal_eta_is_the_mean_solve_time_of_those_done():
    from tether_hil.analysis.optimal import solve_eta

    done = [dataclasses.make_dataclass('S', ['seconds'])(s) for s in (20.0, 40.0)]
    assert solve_eta(done, 3) == '90 s'
    assert solve_eta(done, 12) == '6.0 min'


def test_compare_says_what_it_does_first(capsys, tmp_path, monkeypatch):
    from tether_hil.analysis import tune

    def stop(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(tune, 'tuned_or_tune', stop)
    code, out, err = run(capsys, 'compare', '--orbits', '1', '-o', str(tmp_path / 'c.png'))
    assert code == 130
    assert err.splitlines()[0].startswith('compare: tuning the centre-manifold law')


def tune_result(gain: float):
    """A TuneResult whose tuned decay is ``gain`` x the starting one."""
    from tether_controller.law import derive
    from tether_controller.params import load_controller_config
    from tether_hil.analysis.tune import TuneResult, TuneSettings, Verdict

    start = derive(load_controller_config(CONFIG / 'default.yaml'))
    best = derive(dataclasses.replace(start.config, n_bar=None, decay_per_orbit=(
        gain * start.predicted_decay_per_orbit)))
    ok = Verdict(True, 'ok', (1.0,), (5.0, 90.0))
    return TuneResult(TuneSettings(max_offset_deg=5.0), [], start, ok, best, ok, [], 1, 0)


@pytest.mark.parametrize('gain, edge', [(8.0, True), (6.0, False)])
def test_tune_says_when_its_result_is_the_top_of_the_searched_range(
        capsys, tmp_path, monkeypatch, gain, edge):
    """tune --max-offset-deg 5 reported 8 x the starting decay, the top of its grid, as if
    it were the optimum."""
    from tether_hil.analysis import tune

    monkeypatch.setattr(tune, 'tune', lambda *args, **kwargs: tune_result(gain))
    out_file = tmp_path / 't.yaml'
    code, out, err = run(capsys, 'tune', '--max-offset-deg', '5', '-o', str(out_file),
                         '--jobs', '1')
    assert code == 0, err
    header = [line for line in out_file.read_text().splitlines() if line.startswith('#')]
    assert header[0] == (f'# tether_hil params tuned by: tether-hil tune --params-file '
                         f'config/default.yaml --max-offset-deg 5 -o {out_file}')
    assert header[1].startswith('# from config/default.yaml: ')
    assert ('top of the searched range' in err) is edge
    assert ('top of the searched range' in header[-1]) is edge
    if edge:
        assert f'tether-hil tune --params-file {out_file} --max-offset-deg 5' in err


def test_robustness_names_the_installed_config_by_its_name(capsys, monkeypatch):
    """Without --params-file the header showed the installed config's absolute path."""
    from tether_hil.analysis import robustness

    row = robustness.Row('no fault', True, 40.0, 1.0, True, 0.1, 1.0, 2.0, 10.0, 3.0, 5.0,
                         90.0, 0.0)
    monkeypatch.setattr(robustness, 'robustness', lambda *args, **kwargs: [row])
    code, out, err = run(capsys, 'robustness', '--orbits', '1', '--jobs', '1')
    assert code == 0, err
    assert 'Produced by `tether-hil robustness --params-file config/default.yaml --orbits 1`' \
        in out
