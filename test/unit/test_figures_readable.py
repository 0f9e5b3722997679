"""Issue 27's figures, rendered from small inputs and checked as a reader would look at them:
no legend over the data (pixels: the data drawn alone, under each legend's box), one
colour per law in every figure, units on the dispersions' x axes, and titles that say what
produced the commands."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.compare import comparison_configs, compare, with_ratios
from tether_hil.present import figures
from tether_hil.present.style import LAW_COLOURS, OUTCOME_COLOURS, pyplot
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
MAX_HIDDEN = 0.02  # of a legend box's pixels that may be data


def legend_overlaps(fig) -> list[float]:
    """Per legend of ``fig``: the fraction of its box's pixels that data would paint with
    the legend away (lines, fills, markers, bars; no text, grid, axes or titles); each
    legend must lie inside the figure."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    from matplotlib.legend import Legend

    legends = list({id(a): a for ax in fig.axes for a in ax.get_children()
                    if isinstance(a, Legend)}.values()) + list(fig.legends)
    boxes = [leg.get_window_extent(renderer) for leg in legends]
    page = fig.bbox
    for box in boxes:  # a legend cut by the figure's edge is as unreadable
        assert page.x0 - 1 <= box.x0 and box.x1 <= page.x1 + 1, (box, page)
        assert page.y0 - 1 <= box.y0 and box.y1 <= page.y1 + 1, (box, page)
    fig.set_layout_engine('none')  # freeze the layout just drawn
    for leg in legends:
        leg.set_visible(False)
    labels = [getattr(fig, name, None) for name in ('_suptitle', '_supxlabel', '_supylabel')]
    for text in fig.texts + [t for t in labels if t is not None]:
        text.set_visible(False)
    for ax in fig.axes:
        ax.set_axis_off()  # ticks, labels, grid, spines and the background
        ax.title.set_visible(False)
        for text in ax.texts:
            text.set_visible(False)
    fig.canvas.draw()
    pixels = np.asarray(fig.canvas.buffer_rgba())[::-1]  # row 0 at the bottom, as boxes
    painted = np.any(pixels[..., :3] < 250, axis=-1)
    out = []
    for box in boxes:
        x0, x1 = (int(np.clip(v, 0, painted.shape[1])) for v in (box.x0, box.x1))
        y0, y1 = (int(np.clip(v, 0, painted.shape[0])) for v in (box.y0, box.y1))
        region = painted[y0:y1, x0:x1]
        out.append(float(region.mean()) if region.size else 0.0)
    return out


@pytest.fixture
def keep_figure(monkeypatch):
    """The figure a plot function made, kept open (it closes it after saving)."""
    kept = []
    plt = pyplot()
    close = plt.close
    monkeypatch.setattr(plt, 'close', lambda fig=None: kept.append(fig))
    yield kept
    for fig in kept:
        close(fig)


def colours_of(fig) -> set[tuple]:
    """Every face and edge colour of the data artists in ``fig``."""
    out = set()
    for ax in fig.axes:
        for line in ax.lines:
            out.add(to_rgba(line.get_color())[:3])
        for coll in ax.collections:
            out.update(tuple(c[:3]) for c in coll.get_facecolors())
        for patch in ax.patches:
            out.add(to_rgba(patch.get_facecolor())[:3])
    return out


def test_law_and_outcome_colours_are_distinct():
    law = {to_rgba(c)[:3] for c in LAW_COLOURS.values()}
    assert len(law) == len(LAW_COLOURS)
    assert not law & {to_rgba(c)[:3] for c in OUTCOME_COLOURS.values()}


def test_compare_shows_the_first_orbits_and_no_legend_on_data(tmp_path, keep_figure):
    plant = load_plant_config(CONFIG / 'default.yaml')
    configs = comparison_configs(load_controller_config(CONFIG / 'default.yaml'), None)
    configs = {k: configs[k] for k in ('linear', 'centre_manifold', 'pump')}
    runs = with_ratios(compare(plant, configs, 7.0))
    figures.plot_compare(runs, plant, tmp_path / 'c.png', 'config/default.yaml: 7 orbits')
    fig = keep_figure[0]
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[:2] == ['first 3 orbits', 'all 7 orbits']
    assert fig.axes[0].get_xlim() == (0.0, 3.0)
    assert max(legend_overlaps(fig)) <= MAX_HIDDEN
    law = {to_rgba(LAW_COLOURS[k])[:3] for k in configs}
    assert {to_rgba(line.get_color())[:3] for line in fig.axes[0].lines} - {(0, 0, 0)} == law


def test_roa_legends_stay_off_the_samples(tmp_path, keep_figure):
    from tether_hil.analysis.roa import VERDICTS, RoaSettings, estimate

    plant = load_plant_config(CONFIG / 'default.yaml')
    base = load_controller_config(CONFIG / 'default.yaml')
    configs = {k: v for k, v in comparison_configs(base, None).items()
               if k in ('linear', 'scheduled')}
    result = estimate(plant, configs, RoaSettings(samples=60, orbits=1.0))
    figures.plot_roa(result, plant, derive(base).a1, tmp_path / 'r.png', 'roa')
    fig = keep_figure[0]
    top = next(ax for ax in fig.axes if ax.get_legend() is not None)
    labels = [t.get_text() for t in top.get_legend().get_texts()]
    assert labels[-3:] == [f'sample: {v}' for v in VERDICTS] and len(labels) == 5
    assert max(legend_overlaps(fig)) <= MAX_HIDDEN
    assert {to_rgba(line.get_color())[:3] for line in top.lines} == {
        to_rgba(LAW_COLOURS[k])[:3] for k in configs}


@pytest.fixture(scope='module')
def campaign_result():
    from tether_hil.analysis.campaign.run import run_campaign
    from tether_hil.analysis.campaign.spec import load_campaign
    from tether_hil.offline.engine import EngineSettings

    campaign = load_campaign(CONFIG / 'campaigns' / 'default.yaml')
    campaign = dataclasses.replace(campaign, samples=12, horizon_orbits=1.0)
    return run_campaign(campaign, EngineSettings())


def test_campaign_histograms_colour_by_law_alone(tmp_path, keep_figure, campaign_result):
    figures.plot_histograms(campaign_result, tmp_path / 'h.png')
    fig = keep_figure[0]
    assert max(legend_overlaps(fig)) <= MAX_HIDDEN
    laws = {to_rgba(LAW_COLOURS[k])[:3] for k in campaign_result.campaign.laws}
    assert colours_of(fig) == laws  # min and max: one colour, told apart by hatch


def test_campaign_dispersions_have_units_and_law_colours(tmp_path, keep_figure,
                                                         campaign_result):
    figures.plot_dispersions(campaign_result, tmp_path / 'd.png')
    fig = keep_figure[0]
    assert max(legend_overlaps(fig)) <= MAX_HIDDEN
    labels = {ax.get_xlabel() for ax in fig.axes}
    assert {'subsatellite_mass [kg]', 'initial_offset.phi [rad]', 'orbit_radius [m]',
            'sensor_noise_std.length [m]', 'actuator_time_constant [s]'} <= labels
    assert all('[' in label for label in labels), labels
    laws = {to_rgba(LAW_COLOURS[k])[:3] for k in campaign_result.campaign.laws}
    assert colours_of(fig) - {(0.0, 0.0, 0.0)} <= laws  # black: the target line


def write_bag(tmp_path: Path, params: Path, profile: bool = False) -> Path:
    """A short simulated run as a bag; ``profile``: recorded as an optimal bag is."""
    from tether_hil.bag import PROFILE_RECORD, law_metadata
    from tether_hil.offline.loop import simulate, steps_for_orbits
    from tether_hil.present.trajectory_bag import recorded_parameters, write_trajectory

    plant = load_plant_config(params)
    law = derive(load_controller_config(params))
    traj = simulate(plant, law, steps_for_orbits(plant, 0.5))
    records = None
    if profile:
        records = {PROFILE_RECORD: law_metadata({
            'source': 'tether-hil optimal', 'objective': 'time',
            'tensions_N': [float(t) for t in traj.commanded], 'orbits_to_target': 0.5,
            'claim_met': True, 'settings': {}})}
    return write_trajectory(tmp_path / 'bag', traj, law, recorded_parameters(params),
                            records=records).parent


@pytest.mark.parametrize('case', ['law', 'optimal', 'pump'])
def test_bag_plot_says_what_produced_the_commands(tmp_path, keep_figure, case):
    from tether_hil.present.bag_plot import plot_bag

    params = CONFIG / ('pump.yaml' if case == 'pump' else 'default.yaml')
    bag_dir = write_bag(tmp_path, params, profile=case == 'optimal')
    plot_bag(bag_dir, tmp_path / 'p.png')
    fig = keep_figure[0]
    title = fig._suptitle.get_text()
    labels = [line.get_label() for line in fig.axes[0].lines]
    assert max(legend_overlaps(fig)) <= MAX_HIDDEN
    if case == 'optimal':
        assert 'stored profile (tether-hil optimal)' in title and 'lambda' not in title
    else:
        assert f'commands from the {case if case == "pump" else "centre_manifold"} law' in title
    assert any(label.startswith('predicted') for label in labels) is (case == 'law')


def test_bag_info_prints_tables_and_keeps_its_json(capsys, tmp_path):
    import json

    from tether_hil.cli import main

    bag_dir = write_bag(tmp_path, CONFIG / 'default.yaml', profile=True)
    assert main(['bag', 'info', str(bag_dir)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert max(map(len, lines)) < 140  # no line of JSON thousands of characters long
    row = next(line.split() for line in lines if ' subsatellite_mass ' in line)
    assert row == ['tether_plant', 'subsatellite_mass', '500', 'kg', 'default']
    row = next(line for line in lines if ' initial_offset ' in line)
    assert row.endswith('rad, rad/s, rad, rad/s, m, m/s  from the file')
    assert any(line.split()[:1] == ['lambda'] and line.endswith('s^2') for line in lines)
    assert any(line.startswith('  gains K1..K4') for line in lines)
    assert "the commands: a stored profile (tether-hil optimal), time objective" in out
    assert main(['bag', 'info', str(bag_dir), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert {'path', 'version', 'message_count', 'topics', 'parameters', 'law', 'profile',
            'recovered', 'platform', 'start_ns', 'end_ns', 'duration_s',
            'namespace', 'parameter_changes'} == set(result)
    assert result['parameter_changes'] == []  # an offline bag: none


def test_bag_check_of_a_run_interrupted_before_the_first_state_says_so(capsys, tmp_path):
    """The empty bag an interrupted run leaves used to fail with 'fewer than two states'."""
    from tether_hil import bag
    from tether_hil.bag import PARAMETERS_RECORD, parameters_metadata
    from tether_hil.cli import main
    from tether_hil.present.trajectory_bag import bag_topic, recorded_parameters
    from tether_rig import messages

    parameters = recorded_parameters(CONFIG / 'default.yaml')
    parameters['tether_plant'] = dict(parameters['tether_plant'], stop_after_steps=100)
    topics = [bag_topic(messages.STATE_TOPIC, messages.rig_qos())]
    with bag.BagWriter(tmp_path / 'b', topics,
                       metadata={PARAMETERS_RECORD: parameters_metadata(parameters)}):
        pass
    assert main(['bag', 'check', str(tmp_path / 'b')]) == 1
    out = capsys.readouterr().out
    assert 'continuity: no state recorded: the run was interrupted before the first state' \
        in out.replace('FAIL ', '').replace('[FAIL] ', '')
