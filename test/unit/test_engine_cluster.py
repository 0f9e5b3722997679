"""The Dask paths of the engine: a LocalCluster (--jobs 2), a real ``dask scheduler`` with
two ``dask worker`` processes on 127.0.0.1 (--scheduler), a worker killed mid-run, and a
task's own errors. Every process is started here and stopped by PID; ports are the
system's free ones. Marked slow (test/conftest.py SLOW): clusters take seconds to start."""
from __future__ import annotations

import contextlib
import dataclasses
import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np
import pytest
import yaml

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.campaign.rows import read_table, write_table
from tether_hil.analysis.campaign.run import run_campaign
from tether_hil.analysis.campaign.spec import load_campaign
from tether_hil.analysis.compare import comparison_configs
from tether_hil.analysis.roa import RoaResult, RoaSettings, estimate
from tether_hil.analysis.tune import TuneSettings, judge, probe_offsets
from tether_hil.cli import main
from tether_hil.offline.engine import TASK_TRAJECTORIES, Engine, EngineSettings, split
from tether_hil.rig.supervisor import stop_process
from tether_rig.errors import ConfigError
from tether_sim.params import load_plant_config

DEFAULT = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
BIN = Path(sys.executable).parent
START_S = 120.0  # deadline for a scheduler or worker to come up on the loaded machine
RUN_S = 600.0  # deadline of one roa run
# 5 laws (compare.comparison_configs) x 2500 samples in ROA_TASKS tasks of 2500 trajectories,
# 1 orbit (~270 steps of 20 s) each
ROA = RoaSettings(samples=2500, orbits=1.0, seed=3)
ROA_TASKS = 5
TIMING = ('wall_s', 'jobs', 'trajectory_steps_per_s', 'figure')


def start(args: list[str], log: Path) -> subprocess.Popen:
    with open(log, 'wb') as out:
        return subprocess.Popen([str(BIN / 'dask'), *args], stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def start_worker(address: str, name: str, folder: Path) -> subprocess.Popen:
    """A single-threaded worker without a nanny (its PID is the worker: killed, it stays
    dead), that ends itself if the scheduler is gone for 60 s. No memory limit: without
    one no memory monitor runs, which would resume a worker paused by :func:`set_status`."""
    return start(['worker', address, '--nthreads', '1', '--no-nanny', '--no-dashboard',
                  '--host', '127.0.0.1', '--name', name, '--death-timeout', '60',
                  '--memory-limit', '0'], folder / f'{name}.log')


def set_status(client, workers: list[str], status: str) -> None:
    """Pause or resume (``status`` 'paused' or 'running') ``workers``, and wait until the
    scheduler has it: it gives a paused worker no task."""
    from distributed.core import Status

    value = Status[status]

    def apply(dask_worker) -> None:
        dask_worker.status = value
    client.run(apply, workers=workers)
    deadline = time.monotonic() + START_S
    while any(client.scheduler_info(n_workers=-1)['workers'][w]['status'] != status
              for w in workers):
        assert time.monotonic() < deadline, f'workers {workers} not {status}'
        time.sleep(0.05)


def logs(folder: Path) -> str:
    return '\n'.join(f'--- {p.name}\n{p.read_text(errors="replace")[-3000:]}'
                     for p in sorted(folder.glob('*.log')))


@contextlib.contextmanager
def dask_cluster(folder: Path, workers: Sequence[str]) -> Iterator[tuple[str, list]]:
    """(address, [scheduler, workers...] processes) of a scheduler on a free port, its
    dashboard on another, with the named workers; all stopped by PID at the end."""
    from distributed import Client

    file = folder / 'scheduler.json'
    procs = [start(['scheduler', '--host', '127.0.0.1', '--port', '0',
                    '--dashboard-address', '127.0.0.1:0',
                    '--scheduler-file', str(file), '--idle-timeout', '1800'],
                   folder / 'scheduler.log')]
    try:
        deadline = time.monotonic() + START_S
        while not (file.is_file() and file.read_text().strip()):
            assert procs[0].poll() is None and time.monotonic() < deadline, logs(folder)
            time.sleep(0.1)
        address = json.loads(file.read_text())['address']
        procs += [start_worker(address, name, folder) for name in workers]
        with Client(address, timeout=START_S) as client:
            client.wait_for_workers(len(workers), timeout=START_S)
        yield address, procs
    finally:
        for proc in reversed(procs):  # workers first
            stop_process(proc, 20.0)


@pytest.fixture(scope='module')
def cluster(tmp_path_factory) -> Iterator[tuple[str, Path]]:
    """(address, log folder) of a scheduler with two workers ``a`` and ``b``."""
    folder = tmp_path_factory.mktemp('dask')
    with dask_cluster(folder, ('a', 'b')) as (address, _):
        yield address, folder


@pytest.fixture(scope='module')
def params(tmp_path_factory) -> Path:
    """The default case with a 20 s control period: a quarter of its steps per orbit."""
    path = tmp_path_factory.mktemp('params') / 'p20.yaml'
    text = DEFAULT.read_text()
    assert 'control_period: 5.0 ' in text
    path.write_text(text.replace('control_period: 5.0 ', 'control_period: 20.0 '))
    return path


def roa_args(params: Path) -> list[str]:
    return ['roa', '--params-file', str(params), '--samples', str(ROA.samples), '--orbits',
            '1', '--seed', str(ROA.seed), '--json']


@pytest.fixture(scope='module')
def reference(params) -> RoaResult:
    """The roa run in this process (--jobs 1)."""
    return estimate(load_plant_config(params), laws(params), ROA)


def laws(params: Path) -> dict:
    return comparison_configs(load_controller_config(params), None)


def expected_json(result: RoaResult, params: Path) -> dict:
    summary = result.summary(derive(load_controller_config(params)).a1)
    return json.loads(json.dumps({k: v for k, v in summary.items() if k not in TIMING}))


def cli_json(out: str) -> dict:
    return {k: v for k, v in json.loads(out).items() if k not in TIMING}


@pytest.mark.parametrize('where', ['jobs 2', 'scheduler'])
def test_roa_is_the_same_in_process_on_a_local_cluster_and_on_a_scheduler(
        cluster, params, reference, where):
    settings = EngineSettings(jobs=2) if where == 'jobs 2' else EngineSettings(
        scheduler=cluster[0])
    with Engine(settings) as engine:
        result = estimate(load_plant_config(params), laws(params), ROA, engine)
    assert reference.jobs == 1 and result.jobs == 2
    assert len(split(ROA.samples, TASK_TRAJECTORIES // len(result.names))) == ROA_TASKS  # 2+ each
    assert np.array_equal(result.verdict, reference.verdict)
    assert np.array_equal(result.failure, reference.failure)
    assert 0 < np.mean(result.verdict == 0) < 1  # converged and not: a verdict could differ


def test_roa_cli_on_a_scheduler_prints_the_local_runs_summary_and_the_dashboard(
        cluster, params, reference, tmp_path, capsys):
    address, folder = cluster
    assert main([*roa_args(params), '--scheduler', address, '-o', str(tmp_path / 'r.png')]) == 0
    out, err = capsys.readouterr()
    assert cli_json(out) == expected_json(reference, params), logs(folder)
    dashboard = json.loads((folder / 'scheduler.json').read_text())['services']['dashboard']
    assert (f'roa: 2 Dask worker(s) at {address}, dashboard '
            f'http://127.0.0.1:{dashboard}/status\n') in err


@pytest.fixture(scope='module')
def campaign_file(params, tmp_path_factory) -> Path:
    """A campaign of 300 samples x 2 laws over 1 orbit of the 20 s case, physics, initial
    state and faults dispersed: 2 tasks on two workers, 3 on three (the victim's). Small
    enough for a loaded machine: 1200 samples took over 300 s at load 10 (reference and
    cluster run)."""
    path = tmp_path_factory.mktemp('campaign') / 'c.yaml'
    path.write_text(yaml.safe_dump({
        'params_file': str(params), 'laws': ['centre_manifold', 'scheduled'], 'seed': 5,
        'samples': 300, 'horizon_orbits': 1.0,
        'target': {'amplitude_deg': 8.0, 'theta_max_deg': 20.0, 'length_max': 0.3},
        'dispersions': {
            'subsatellite_mass': {'distribution': 'normal', 'relative': 0.05},
            'initial_offset.phi': {'distribution': 'uniform', 'low': 0.05, 'high': 0.6},
            'sensor_noise_std.phi': {'distribution': 'uniform', 'low': 0.0, 'high': 0.005},
            'command_drop_probability': {'distribution': 'uniform', 'low': 0.0,
                                         'high': 0.1}}}, sort_keys=False))
    return path


@pytest.fixture(scope='module')
def campaign_reference(campaign_file, tmp_path_factory) -> dict:
    """The campaign's runs table, run in this process (--jobs 1)."""
    result = run_campaign(load_campaign(campaign_file), EngineSettings(),
                          chunk_samples=100)  # other tasks than the cluster's: same rows
    table = read_table(write_table(result, tmp_path_factory.mktemp('ref') / 'runs.parquet',
                                   'parquet'))
    assert {'converged', 'not converged'} <= set(table['outcome'])  # an outcome could differ
    return table


def same_table(path: Path, reference: dict) -> bool:
    """The runs table at ``path`` equals ``reference`` value for value (NaN equal to NaN)."""
    table = read_table(path)
    return table.keys() == reference.keys() and all(
        np.array_equal(np.array(table[k], dtype=float), np.array(reference[k], dtype=float),
                       equal_nan=True) if isinstance(reference[k][0], float)
        else table[k] == reference[k] for k in reference)


def campaign_args(campaign_file: Path, out: Path) -> list[str]:
    return ['campaign', str(campaign_file), '-o', str(out), '--json']


def test_campaign_on_a_scheduler_writes_the_local_runs_table(
        cluster, campaign_file, campaign_reference, tmp_path, capsys):
    address, folder = cluster
    assert main([*campaign_args(campaign_file, tmp_path / 'out'), '--scheduler',
                 address]) == 0, logs(folder)
    err = capsys.readouterr().err
    assert same_table(tmp_path / 'out' / 'runs.parquet', campaign_reference)
    assert f'campaign: 2 Dask worker(s) at {address}, dashboard' in err


@pytest.mark.parametrize('verb', ['roa', 'campaign'])
def test_a_worker_killed_mid_run_costs_time_not_results(
        cluster, params, reference, campaign_file, campaign_reference, tmp_path, verb):
    """A third worker joins, is killed (SIGKILL) while it runs a task of the roa run or the
    campaign, and the scheduler runs that task again on the others: same results. The
    others are paused until the victim has a task: else the scheduler may give it none (on
    an idle machine the others finished a campaign first)."""
    from distributed import Client

    address, folder = cluster
    args = (roa_args(params) + ['-o', str(tmp_path / 'r.png')] if verb == 'roa'
            else campaign_args(campaign_file, tmp_path / 'out'))
    victim = start_worker(address, 'victim', folder)
    run = None
    try:
        with Client(address, timeout=START_S) as client:
            client.wait_for_workers(3, timeout=START_S)
            workers = client.scheduler_info(n_workers=-1)['workers']
            where = next(w for w, info in workers.items() if info['name'] == 'victim')
            others = [w for w in workers if w != where]
            set_status(client, others, 'paused')
            try:
                run = subprocess.Popen([str(BIN / 'tether-hil'), *args, '--scheduler',
                                        address], stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
                deadline = time.monotonic() + RUN_S
                while not (lost := client.processing(workers=[where]).get(where)):
                    assert run.poll() is None, 'the run ended before the victim had a task'
                    assert time.monotonic() < deadline, logs(folder)
                    time.sleep(0.05)
            finally:
                set_status(client, others, 'running')
            victim.send_signal(signal.SIGKILL)
            victim.wait(timeout=START_S)
        out, err = run.communicate(timeout=RUN_S)
        assert run.returncode == 0, err + logs(folder)
        if verb == 'roa':
            assert all(key.startswith('_run_chunk-') for key in lost)
            assert cli_json(out) == expected_json(reference, params)
        else:
            assert all(key.startswith('run_chunk-') for key in lost)
            assert same_table(tmp_path / 'out' / 'runs.parquet', campaign_reference)
    finally:
        for proc in (run, victim):
            if proc is not None:
                stop_process(proc, 20.0)


def test_on_a_local_cluster_errors_order_and_tune_verdicts_are_as_in_process():
    in_process = Engine(EngineSettings())
    solver_fails = "raise RuntimeError('no solution from 1.5')"  # what a solver raises
    plant, start = load_plant_config(DEFAULT), load_controller_config(DEFAULT)
    settings = TuneSettings(max_offset_deg=8.0, orbits=1.0, settle_orbits=0.5)
    candidates = [derive(dataclasses.replace(start, decay_per_orbit=d)) for d in (20.0, 400.0)]
    offsets = [o for _, o in probe_offsets(settings, plant.system.nominal_length)]
    with Engine(EngineSettings(jobs=2)) as local:
        for engine in (in_process, local):
            with pytest.raises(ConfigError, match=r'^split\(0, 2\): need n >= 1 and size '
                                                  r'>= 1$'):
                engine.run(split, [(5, 2), (0, 2), (3, 1)])
            with pytest.raises(RuntimeError, match=r'^no solution from 1\.5$'):
                engine.run(exec, [('pass',), (solver_fails,)])
        seen = []
        results = local.run(split, [(n, 2) for n in range(1, 9)],
                            lambda done, total: seen.append((done, total)))
        verdicts = judge(candidates, plant, settings, offsets, local)
    assert [[p.tolist() for p in r] for r in results] == [
        [p.tolist() for p in split(n, 2)] for n in range(1, 9)]
    assert seen == [(i, 8) for i in range(0, 9)]
    assert verdicts == judge(candidates, plant, settings, offsets)
    assert [v.reason.split()[0] for v in verdicts] == ['fitted', 'clamped']  # two verdicts


def test_a_scheduler_lost_mid_run_is_one_line_exit_3(params, tmp_path):
    from distributed import Client

    with dask_cluster(tmp_path, ('only',)) as (address, procs):
        run = subprocess.Popen([str(BIN / 'tether-hil'), *roa_args(params), '--scheduler',
                                address, '-o', str(tmp_path / 'r.png')], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
        try:
            with Client(address, timeout=START_S) as client:
                deadline = time.monotonic() + RUN_S
                while not any(client.processing().values()):
                    assert run.poll() is None, 'the run ended before it had a task running'
                    assert time.monotonic() < deadline, logs(tmp_path)
                    time.sleep(0.05)
            procs[0].send_signal(signal.SIGKILL)
            out, err = run.communicate(timeout=RUN_S)
        finally:
            stop_process(run, 20.0)
    assert run.returncode == 3, err
    assert out == '' and 'Traceback' not in err
    assert err.splitlines()[-1].startswith(f'tether-hil: failed: {address}: lost the Dask '
                                           'scheduler mid-run')


def test_a_local_cluster_leaves_no_dask_scratch_space_in_tmpdir(monkeypatch, tmp_path):
    """The cluster's workers spill into a temporary folder of their own, removed on close
    (they used to leave dask-scratch-space in TMPDIR)."""
    import tempfile

    tmp = tmp_path / 'tmp'
    tmp.mkdir()
    monkeypatch.setenv('TMPDIR', str(tmp))
    monkeypatch.setattr(tempfile, 'tempdir', None)  # gettempdir() reads TMPDIR again
    with Engine(EngineSettings(jobs=2)) as local:
        assert local.run(split, [(3, 2)])[0][0].tolist() == split(3, 2)[0].tolist()
        assert list(tmp.iterdir())  # the scratch folder is in TMPDIR while the cluster runs
    assert list(tmp.iterdir()) == []
