"""tether-hil campaign: the campaign file, sampling, the fault bank against the plant's
injector, per-row batch runs against the scalar simulator, outcomes, outputs, replay."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from tether_controller.law import LawBank, derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.campaign.report import wilson
from tether_hil.analysis.campaign.rows import (read_table, replay_outcome, write_row_params,
                                               write_table)
from tether_hil.analysis.campaign.run import run_campaign
from tether_hil.analysis.campaign.sample import sample
from tether_hil.analysis.campaign.spec import Campaign, load_campaign
from tether_hil.cli import main
from tether_hil.offline.batch import run_batch
from tether_hil.offline.engine import EngineSettings
from tether_hil.offline.loop import simulate
from tether_hil.offline.metrics import amplitude, measured_in
from tether_rig.errors import ConfigError
from tether_sim.faults import FaultBank, FaultConfig, FaultInjector, ScheduledFault
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
DEFAULT = CONFIG / 'default.yaml'
BASE = load_plant_config(DEFAULT)
NOMINAL = -BASE.system.nominal_tension_magnitude()
PERIOD_NS = round(BASE.control_period * 1e9)

SMALL = {  # a short campaign with a mix of outcomes: scheduled converges, the other not
    'params_file': str(DEFAULT), 'laws': ['centre_manifold', 'scheduled'], 'seed': 3,
    'samples': 6, 'horizon_orbits': 2.0, 'target': {'amplitude_deg': 5.0},
    'dispersions': {
        'subsatellite_mass': {'distribution': 'normal', 'relative': 0.05},
        'nominal_length': {'distribution': 'uniform', 'low': 19500.0, 'high': 20500.0},
        'initial_offset.phi': {'distribution': 'truncated_normal', 'mean': 0.17, 'std': 0.03,
                               'low': 0.1, 'high': 0.25},
        'sensor_noise_std.phi': {'distribution': 'uniform', 'low': 0.0, 'high': 0.003},
        'sensor_bias.length': {'distribution': 'normal', 'mean': 0.0, 'std': 2.0},
        'command_delay_periods': {'distribution': 'uniform', 'low': 0, 'high': 2},
        'command_drop_probability': {'distribution': 'uniform', 'low': 0.0, 'high': 0.2},
        'actuator_time_constant': {'distribution': 'uniform', 'low': 0.0, 'high': 20.0},
    }}


def write_campaign(folder: Path, doc: dict, name: str = 'c.yaml') -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def small(tmp_path: Path, **changes) -> Campaign:
    return load_campaign(write_campaign(tmp_path, SMALL | changes))


def disperse(name: str, **spec) -> dict:
    return {'dispersions': {name: spec}}


@pytest.mark.parametrize('changes, message', [
    (disperse('subsatellite_mass', distribution='lognormal', std=1.0),
     'dispersions.subsatellite_mass.distribution'),
    (disperse('tether_colour', distribution='uniform', low=0.0, high=1.0),
     'dispersions.tether_colour: unknown parameter'),
    (disperse('nominal_length', distribution='uniform', low=2.0, high=1.0),
     'dispersions.nominal_length: low = 2.0 must be < high = 1.0'),
    (disperse('nominal_length', distribution='uniform', low=1.0),
     'dispersions.nominal_length: a uniform takes low, high; high missing'),
    (disperse('nominal_length', distribution='normal', std=1.0, relative=0.1),
     'needs one of std or relative'),
    (disperse('nominal_length', distribution='normal', std=-1.0), 'std = -1.0: must be > 0'),
    (disperse('nominal_length', distribution='normal', std=1.0, low=0.0),
     'a normal takes mean, std, relative; not low'),
    (disperse('nominal_length', distribution='uniform', low='short', high=1.0),
     "dispersions.nominal_length.low = 'short': must be a number"),
    (disperse('nominal_length', distribution='truncated_normal', std=1.0, low=30000.0,
              high=30001.0), 'holds almost none of the normal'),
    (disperse('initial_offset.psi', distribution='uniform', low=0.0, high=1.0),
     'unknown parameter'),
    (disperse('subsatellite_mass', distribution='normal', mean=0.0, std=1.0),
     'is not a valid plant'),
    ({'samples': 0}, 'samples = 0: must be in 1..'),
    ({'samples': 2.5}, 'samples = 2.5: must be an integer'),
    ({'horizon_orbits': -1}, 'horizon_orbits = -1: must be > 0'),
    ({'laws': ['centre_manifold', 'bang_bang']}, 'laws ='),
    ({'law': 'linear'}, 'law and laws: give one of them'),
    ({'colour': 'red'}, "'colour': unknown key"),
    ({'params_file': 'missing.yaml'}, 'is not a file'),
    ({'target': {'amplitude_deg': 0}}, 'target.amplitude_deg = 0: must be > 0'),
    ({'target': {'speed': 1}}, 'target = '),
])
def test_bad_campaign_files_are_refused_in_one_line(tmp_path, changes, message):
    path = write_campaign(tmp_path, SMALL | changes)
    with pytest.raises(ConfigError) as err:
        run_campaign(load_campaign(path), EngineSettings())
    text = str(err.value)
    assert message in text and str(path) in text and '\n' not in text


def test_a_campaign_file_that_is_not_yaml_or_not_a_mapping(tmp_path):
    for text, message in (('a: [1', 'not YAML'), ('- 1\n', 'must be a mapping'),
                          ('samples: 3\n', 'params_file: missing')):
        (tmp_path / 'c.yaml').write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_campaign(tmp_path / 'c.yaml')


def test_the_shipped_campaign_is_valid():
    c = load_campaign(CONFIG / 'campaigns' / 'default.yaml')
    values = sample(c, BASE)
    assert set(values) == {d.parameter for d in c.dispersions} | {'fault_seed'}
    assert all(v.shape == (c.samples,) for v in values.values())


def test_sampling_is_seeded_and_each_parameter_has_its_own_stream(tmp_path):
    c = small(tmp_path)
    one, two = sample(c, BASE), sample(c, BASE)
    assert all(np.array_equal(one[k], two[k]) for k in one)
    fewer = small(tmp_path, dispersions={'nominal_length': SMALL['dispersions'][
        'nominal_length']})
    assert np.array_equal(sample(fewer, BASE)['nominal_length'], one['nominal_length'])
    other = sample(small(tmp_path, seed=4), BASE)
    assert not np.array_equal(other['nominal_length'], one['nominal_length'])
    phi = one['initial_offset.phi']
    assert np.all((phi >= 0.1) & (phi <= 0.25))
    assert one['command_delay_periods'].dtype.kind == 'i'
    assert set(one['command_delay_periods']) <= {0, 1, 2}


def same(a, b) -> bool:
    if isinstance(a, list):
        return a == b
    return np.array_equal(a, b, equal_nan=a.dtype.kind == 'f')


def test_results_do_not_depend_on_the_chunking(tmp_path):
    c = small(tmp_path, samples=5, horizon_orbits=0.5)
    one = run_campaign(c, EngineSettings(), chunk_samples=2)
    two = run_campaign(c, EngineSettings(), chunk_samples=5)
    assert one.tasks == 3 and two.tasks == 1
    assert list(one.table) == list(two.table)
    for name in one.table:
        assert same(one.table[name], two.table[name]), name


MIXED_FAULTS = [
    FaultConfig(),
    FaultConfig(sensor_noise_std=(1e-3, 1e-6, 2e-3, 1e-6, 1.0, 1e-3),
                sensor_bias=(0.01, 0.0, 0.0, 0.0, -2.0, 0.0), seed=3),
    FaultConfig(sensor_quantum=(0.0, 0.0, 0.0, 0.0, 0.5, 0.0),
                sensor_noise_std=(0.0, 0.0, 1e-3, 0.0, 0.0, 0.0), seed=9),
    FaultConfig(delay_periods=3, drop_probability=0.2, seed=5),
    FaultConfig(actuator_time_constant=30.0, actuator_rate_limit=0.05, seed=1),
    FaultConfig(delay_periods=1, drop_probability=0.5, actuator_time_constant=10.0, seed=2),
]


def test_the_fault_bank_runs_each_row_as_the_plants_injector_bit_for_bit():
    """n rows of mixed faults at once (rows leaving the bank midway) equal n injectors."""
    scalar = [FaultInjector(f, PERIOD_NS, NOMINAL, BASE.limits) for f in MIXED_FAULTS]
    bank = FaultBank(MIXED_FAULTS, PERIOD_NS, NOMINAL, BASE.limits)
    rows = np.arange(len(MIXED_FAULTS))
    rng = np.random.default_rng(0)
    for k in range(300):
        true = BASE.system.equilibrium_state() + rng.normal(0.0, 0.01, 6)
        requested = -rng.uniform(0.0, 120.0, len(MIXED_FAULTS))
        measured = bank.measure(tuple(np.full(rows.size, x) for x in true))
        applied, clamped, events = bank.command_path(requested[rows], k * PERIOD_NS)
        for j, i in enumerate(rows):
            assert tuple(float(m[j]) for m in measured) == scalar[i].measure(tuple(true))
            t, c, e = scalar[i].command_path(float(requested[i]), k * PERIOD_NS)
            assert (float(applied[j]), bool(clamped[j])) == (t, c)
            assert frozenset(name for name, m in events.items() if m[j]) == e
        if k == 150:  # rows 1 and 3 leave, as failed trajectories leave a batch
            keep = np.array([True, False, True, False, True, True])
            bank, rows = bank.take(keep), rows[keep]
    for j, i in enumerate(rows):
        assert {name: int(c[j]) for name, c in bank.counts.items()} == scalar[i].counts
    assert scalar[3].counts['dropped'] > 0 and scalar[4].counts['rate_limited'] > 0


def test_the_bank_shares_the_schedule_and_refuses_rows_that_do_not():
    silent = FaultConfig(schedule=(ScheduledFault('controller_silent', 0.0, 10.0),))
    with pytest.raises(ConfigError, match='share scheduled_faults'):
        FaultBank([silent, FaultConfig()], PERIOD_NS, NOMINAL, BASE.limits)


def test_batch_rows_with_their_own_system_and_faults_follow_the_scalar_simulator():
    base_law = load_controller_config(DEFAULT)
    systems = [dataclasses.replace(BASE.system, subsatellite_mass=m, nominal_length=ls)
               for m, ls in ((500.0, 20000.0), (450.0, 19000.0), (560.0, 21000.0))]
    faults = [MIXED_FAULTS[1], MIXED_FAULTS[5], FaultConfig()]
    laws = [derive(dataclasses.replace(base_law, system=s)) for s in systems]
    offsets = np.array([[0.17, 0.0, 0.02, 1e-5, 100.0, 0.1], [0.1, 1e-4, 0.0, 0.0, 0.0, 0.0],
                        [0.2, 0.0, -0.05, 0.0, -300.0, 0.0]])
    steps = 300
    batch = run_batch(BASE, LawBank(laws, np.arange(3)), offsets, steps, tail_steps=steps,
                      systems=systems, faults=faults)
    scale = np.array([1.0, 1e-3, 1.0, 1e-3, 2e4, 20.0])
    for i in range(3):
        plant = dataclasses.replace(BASE, system=systems[i], initial_offset=tuple(offsets[i]),
                                    faults=faults[i])
        traj = simulate(plant, laws[i], steps)
        assert batch.failed_at[i] == -1
        # numpy's sin and cos may differ from libm's in the last bit: not bit for bit
        assert np.max(np.abs(batch.final[i] - traj.states[-1]) / scale) < 1e-10
        assert np.allclose(batch.amplitude[i], amplitude(traj.states, laws[i].a1), rtol=1e-10)
        assert batch.clamped_steps[i] == traj.clamped.sum()
        assert batch.tension_min[i] == pytest.approx(-traj.applied.max(), rel=1e-10)
        assert batch.tension_max[i] == pytest.approx(-traj.applied.min(), rel=1e-10)

    # a model error: row i's law designed for another system than its plant's truth
    wrong = run_batch(BASE, LawBank(laws, np.arange(3)), offsets, steps, tail_steps=steps,
                      systems=systems[::-1], faults=faults)
    for i in range(3):
        plant = dataclasses.replace(BASE, system=systems[::-1][i],
                                    initial_offset=tuple(offsets[i]), faults=faults[i])
        traj = simulate(plant, laws[i], steps)
        assert (traj.truth is None) == (i == 1)
        _, a1 = measured_in(traj, laws[i])
        assert np.max(np.abs(wrong.final[i] - traj.states[-1]) / scale) < 1e-10
        assert np.allclose(wrong.amplitude[i], amplitude(traj.states, a1), rtol=1e-10)
        station = laws[i].system.nominal_length
        assert wrong.tail_length_max[i] == pytest.approx(
            np.max(np.abs(traj.states[1:, 4] - station)), rel=1e-9)
    inward = dataclasses.replace(systems[0], equilibrium='inward')
    with pytest.raises(ConfigError, match='equilibrium'):
        run_batch(BASE, LawBank(laws, np.arange(3)), offsets, 2,
                  systems=[inward] + systems[1:])


@pytest.mark.parametrize('k, n, interval', [
    (5, 10, (0.2366, 0.7634)), (0, 10, (0.0, 0.2775)), (10, 10, (0.7225, 1.0)),
    (81, 263, (0.2553, 0.3662))])
def test_wilson_interval_against_known_values(k, n, interval):
    assert wilson(k, n) == pytest.approx(interval, abs=1e-4)


def test_wilson_narrows_with_confidence():
    lo90, hi90 = wilson(30, 50, 0.90)
    lo99, hi99 = wilson(30, 50, 0.99)
    assert lo99 < lo90 < 0.6 < hi90 < hi99


@pytest.fixture(scope='module')
def result(tmp_path_factory):
    return run_campaign(small(tmp_path_factory.mktemp('campaign')), EngineSettings())


COLUMNS = ['row', 'sample', 'law', *SMALL['dispersions'], 'fault_seed', 'outcome', 'reason',
           'orbits_to_target', 'initial_amplitude_deg', 'final_amplitude_deg',
           'tension_min_N', 'tension_max_N', 'clamped_fraction', 'theta_max_deg',
           'length_max_m', 'length_max_fraction', 'failed_at_orbit']


@pytest.mark.parametrize('fmt', ['parquet', 'csv'])
def test_the_runs_table_has_one_row_per_run_and_its_columns(result, tmp_path, fmt):
    table = read_table(write_table(result, tmp_path / f'runs.{fmt}', fmt))
    assert list(table) == COLUMNS
    assert len(table['row']) == 12
    assert [str(v) for v in table['law'][:2]] == ['centre_manifold', 'scheduled']
    assert set(map(str, table['outcome'])) <= {'converged', 'not converged', 'failed'}
    assert float(table['subsatellite_mass'][0]) == result.table['subsatellite_mass'][0]


def test_outcomes_are_judged_and_replayed_by_simulate(result, tmp_path):
    t = result.table
    assert {'converged', 'not converged'} <= set(t['outcome'])
    c = result.campaign
    resolution = 1.0 / 100 + 1e-9  # SAMPLES_PER_ORBIT: the batch samples A on that grid
    for outcome in ('converged', 'not converged'):
        row = t['outcome'].index(outcome)
        path = write_row_params(result, row, tmp_path / f'row_{row}.yaml')
        replayed, reason, reached = replay_outcome(path, c.horizon_orbits, c.target)
        assert (replayed, reason) == (outcome, t['reason'][row])
        if outcome == 'converged':
            assert 0.0 <= t['orbits_to_target'][row] - reached <= resolution
        plant = load_plant_config(path)
        assert plant.system.subsatellite_mass == t['subsatellite_mass'][row]
        assert plant.faults.seed == t['fault_seed'][row]
        assert load_controller_config(path).law == t['law'][row]


def test_a_model_error_campaign_designs_the_laws_on_the_base_and_replays_as_a_split(
        tmp_path):
    """model_error: true: every law derived for the base physics, the sampled physics the
    plant's truth alone; a row's params file puts it in the plant's section, and simulate
    on it judges the row as the campaign did."""
    c = small(tmp_path, samples=3, horizon_orbits=1.0, laws=['centre_manifold'],
              model_error=True)
    assert c.model_error and not small(tmp_path).model_error
    result = run_campaign(c, EngineSettings())
    t = result.table
    for row in range(3):
        path = write_row_params(result, row, tmp_path / f'row_{row}.yaml')
        plant, controller = load_plant_config(path), load_controller_config(path)
        assert plant.system.subsatellite_mass == t['subsatellite_mass'][row]
        assert plant.system.nominal_length == t['nominal_length'][row]
        assert controller.system == BASE.system  # the law's model: the base case's
        replayed, reason, reached = replay_outcome(path, c.horizon_orbits, c.target)
        assert (replayed, reason) == (t['outcome'][row], t['reason'][row])
        length = np.array(t['length_max_m'][row]) / BASE.system.nominal_length
        assert t['length_max_fraction'][row] == pytest.approx(length)
    from tether_hil.analysis.campaign.report import summarize, summary_text

    summary = summarize(result)
    assert summary['model_error'] is True
    assert 'dispersed: subsatellite_mass, nominal_length' in summary_text(summary, {})
    assert "(model error: the laws designed on the base case's physics" in \
        summary_text(summary, {})
    with pytest.raises(ConfigError, match="model_error = 'yes': must be true or false"):
        small(tmp_path, model_error='yes')


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_cli_writes_table_summary_plots_and_replayable_worst_cases(tmp_path, capsys):
    path = write_campaign(tmp_path, SMALL | {'samples': 3, 'horizon_orbits': 1.0})
    out = tmp_path / 'out'
    code, text, err = cli(capsys, 'campaign', path, '-o', out, '--jobs', 1, '--json',
                          '--replay-worst')
    assert code == 0, err
    summary = json.loads(text)
    for row in summary['laws'].values():  # the scalar simulator agrees with every worst case
        for w in row['worst']:
            assert w['replayed_outcome'] == w['outcome'] + (f' ({w["reason"]})'
                                                            if w['reason'] else '')
    assert set(summary['laws']) == {'centre_manifold', 'scheduled'}
    for row in summary['laws'].values():
        assert row['converged'] + row['not_converged'] + row['failed'] == row['runs'] == 3
        lo, hi = row['success_interval']
        assert lo <= row['success_rate'] <= hi
        assert row['worst'] and all(Path(w['params_file']).is_file() for w in row['worst'])
    for name in ('runs.parquet', 'summary.json', 'summary.txt'):
        assert (out / name).is_file()
    for name in ('histograms.png', 'dispersions.png'):
        assert (out / name).stat().st_size > 10_000
        assert str(out / name) in summary['outputs'].values()
    assert json.loads((out / 'summary.json').read_text())['laws'] == summary['laws']
    assert 'campaign: 3 samples x 2 law(s)' in err
    worst = summary['laws']['scheduled']['worst'][0]
    code, text, err = cli(capsys, 'simulate', '--params-file', worst['params_file'],
                          '--orbits', 1.0, '--bag', tmp_path / 'bag',
                          '--json')
    assert code == 0, err
    final = json.loads(text)['final_amplitude_deg']
    assert final == pytest.approx(worst['final_amplitude_deg'], rel=1e-9)
    # an existing output is refused before any work, in one line
    code, text, err = cli(capsys, 'campaign', path, '-o', out, '--jobs', 1)
    assert code == 2 and 'exists and is not empty; pass --overwrite' in err
    assert err.count('\n') == 1


def test_the_cli_refuses_a_missing_output_folder_before_the_work(tmp_path, capsys):
    path = write_campaign(tmp_path, SMALL)
    code, _, err = cli(capsys, 'campaign', path, '-o', tmp_path / 'no' / 'out')
    assert code == 2 and 'does not exist' in err and 'campaign: ' not in err
    code, _, err = cli(capsys, 'campaign', path, '-o', tmp_path / 'out', '--confidence', 1.5)
    assert code == 2 and '--confidence 1.5: must be in (0, 1)' in err
    assert not (tmp_path / 'out').exists()


def test_the_table_is_csv_when_pyarrow_is_missing(tmp_path, capsys, monkeypatch):
    import tether_hil.analysis.campaign.rows

    monkeypatch.setattr(tether_hil.analysis.campaign.rows, 'have_pyarrow', lambda: False)
    path = write_campaign(tmp_path, SMALL | {'samples': 1, 'horizon_orbits': 0.2})
    code, _, err = cli(capsys, 'campaign', path, '-o', tmp_path / 'out', '--jobs', 1)
    assert code == 0, err
    assert 'pyarrow is not installed: the runs table is CSV' in err
    assert list(read_table(tmp_path / 'out' / 'runs.csv')) == COLUMNS
    code, _, err = cli(capsys, 'campaign', path, '-o', tmp_path / 'o2', '--format', 'parquet')
    assert code == 2 and 'needs pyarrow' in err
    monkeypatch.undo()  # pyarrow back: --overwrite replaces the CSV table with Parquet
    code, _, err = cli(capsys, 'campaign', path, '-o', tmp_path / 'out', '--jobs', 1,
                       '--overwrite')
    assert code == 0, err
    assert (tmp_path / 'out' / 'runs.parquet').is_file()
    assert not (tmp_path / 'out' / 'runs.csv').exists()


def test_the_worst_cases_come_first():
    from tether_hil.analysis.campaign.report import badness
    from tether_hil.analysis.campaign.spec import Target

    table = {'outcome': ['converged', 'not converged', 'failed', 'not converged', 'converged'],
             'failed_at_orbit': [np.nan, np.nan, 4.0, np.nan, np.nan],
             'final_amplitude_deg': [1.0, 3.5, np.nan, 2.5, 1.0],
             'theta_max_deg': [3.0, 5.0, np.nan, 180.0, 3.0],
             'length_max_fraction': [0.1, 0.1, np.nan, 0.9, 0.1],
             'orbits_to_target': [2.0, np.nan, np.nan, np.nan, 6.0]}
    target = Target(amplitude_deg=3.0, theta_max_deg=20.0, length_max=0.3)
    order = sorted(range(5), key=lambda i: badness(table, i, target))
    assert order == [2, 3, 1, 4, 0]  # failed; the tumble (9 x its bound); A 1.17 x; slowest
