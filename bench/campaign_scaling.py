"""Scaling of the batch engine (:mod:`tether_hil.offline.engine`): trajectory-steps/s against
workers.

    ./dev python bench/campaign_scaling.py [--tasks 8] [--steps 1086] [--repeats 3]

Runs the roa task (:func:`tether_hil.analysis.roa._run_chunk`: five laws on a share of the offsets,
``TASK_TRAJECTORIES`` trajectories per task) through :class:`tether_hil.offline.engine.Engine` in
this process (``--jobs 1``) and on a LocalCluster of 1 and 2 workers. Each task times
itself on its worker, so the engine's cost is what the wall time adds to the tasks' own:

* overhead per task = (wall x workers - sum of the tasks' times) / tasks, also as a share
  of the mean task time (scheduling, pickling, the idle tail: the engine's whole cost);
* lost to the engine = 1 - sum of the tasks' times / (wall x workers).

Also: ``run_batch`` alone at several batch sizes (why tasks have the size they have), the
scalar :func:`tether_hil.offline.loop.simulate` (cost per trajectory-step against the batch's),
the cluster's start-up, and a projection of a 10^6-trajectory campaign of 10 orbits on N
workers from the measured per-worker rate and loss. Prints Markdown (the BENCHMARKS.md
section); figures are min / median / max over the repeats. Nothing here asserts a speed.
"""
from __future__ import annotations

import argparse
import contextlib
import logging
import os
import statistics
import time
from pathlib import Path
from typing import Iterator

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.compare import comparison_configs
from tether_hil.analysis.roa import RoaSettings, _run_chunk, sample_offsets
from tether_hil.offline.engine import TASK_TRAJECTORIES, Engine, EngineSettings
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_sim.params import load_plant_config

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PARAMS = REPO / 'config' / 'default.yaml'
CAMPAIGN = 1_000_000  # trajectories of the projected campaign
CAMPAIGN_ORBITS = 10.0
PROJECTED_WORKERS = (1, 2, 8, 32, 128)
BATCH_SIZES = (250, 500, 1000, 2500, 5000)


def timed_chunk(*args) -> tuple[float, int]:
    """The roa task, timed on its worker: (seconds, trajectory-steps). Defined in
    ``__main__``, so Dask ships it to the workers by value."""
    start = time.perf_counter()
    batch = _run_chunk(*args)
    return time.perf_counter() - start, batch.failed_at.size * batch.steps


@contextlib.contextmanager
def cluster_engine(label: str, workers: int) -> Iterator[Engine]:
    """The engine of one row: in process, a one-worker LocalCluster reached as a scheduler
    (the --scheduler path), or --jobs 2 (the LocalCluster path)."""
    if label.startswith('in process'):
        yield Engine(EngineSettings())
    elif workers == 1:
        from distributed import LocalCluster

        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                          host='127.0.0.1', dashboard_address=None,
                          silence_logs=logging.ERROR) as cluster:
            with Engine(EngineSettings(scheduler=cluster.scheduler_address)) as engine:
                yield engine
    else:
        with Engine(EngineSettings(jobs=workers)) as engine:
            yield engine


def load() -> str:
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


def spread(values: list[float], spec: str) -> str:
    v = sorted(values)
    return f'{v[0]:{spec}} / **{statistics.median(v):{spec}}** / {v[-1]:{spec}}'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--tasks', type=int, default=8, help='tasks per engine run')
    parser.add_argument('--steps', type=int, default=1086, help='steps per trajectory')
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args()
    began, load_before = time.monotonic(), load()
    plant = load_plant_config(DEFAULT_PARAMS)
    configs = list(comparison_configs(load_controller_config(DEFAULT_PARAMS),
                                      load_controller_config(REPO / 'config' / 'tuned.yaml'))
                   .values())
    laws = len(configs)
    a1 = derive(configs[0]).a1
    per_task = TASK_TRAJECTORIES // laws  # samples per task, as roa.estimate splits them
    offsets = sample_offsets(RoaSettings(samples=per_task * args.tasks), plant, a1)
    tasks = [(plant, configs, offsets[i * per_task:(i + 1) * per_task], args.steps,
              args.steps) for i in range(args.tasks)]
    traj_steps = per_task * laws * args.tasks * args.steps
    out = ['## Batch engine scaling (`bench/campaign_scaling.py`)\n',
           f'{args.tasks} tasks of {per_task * laws} trajectories ({laws} laws x {per_task} '
           f'offsets, the roa task) x {args.steps} steps = {traj_steps:,} trajectory-steps '
           f'per run, {args.repeats} repeats; each task timed on its worker. Load '
           f'average (1/5/15 min) at the start {load_before}.\n']

    # run_batch alone, by batch size (one core, this process)
    sizes = []
    for n in BATCH_SIZES:
        samples = max(1, n // laws)
        off = sample_offsets(RoaSettings(samples=samples), plant, a1)
        steps = max(50, args.steps // 4)
        rates = []
        for _ in range(args.repeats):
            seconds, done = timed_chunk(plant, configs, off, steps, steps)
            rates.append(done / seconds)
        sizes.append(f'| {samples * laws:,} | {spread(rates, ",.3g")} |')
    out += ['`run_batch` alone in this process (one core), trajectories per batch '
            f'({max(50, args.steps // 4)} steps):\n', '| trajectories | trajectory-steps/s |',
            '|---|---|', *sizes, '']

    # the scalar simulate, for the cost per trajectory-step
    scalar_steps = 20_000
    scalar = []
    law = derive(load_controller_config(DEFAULT_PARAMS))
    for _ in range(args.repeats):
        start = time.perf_counter()
        simulate(plant, law, scalar_steps)
        scalar.append(scalar_steps / (time.perf_counter() - start))

    rows, startup, per_worker, losses = [], [], {}, {}
    for label, workers in (('in process (--jobs 1)', 1), ('LocalCluster, 1 worker', 1),
                           ('LocalCluster, 2 workers (--jobs 2)', 2)):
        walls, rates, overheads, shares, lost, worker_rates = [], [], [], [], [], []
        for _ in range(args.repeats):
            start = time.perf_counter()
            with cluster_engine(label, workers) as engine:
                if not engine.settings.in_process:
                    startup.append(time.perf_counter() - start)
                assert engine.workers == workers
                start = time.perf_counter()
                results = engine.run(timed_chunk, tasks)
                wall = time.perf_counter() - start
            busy = sum(r[0] for r in results)
            walls.append(wall)
            rates.append(traj_steps / wall)
            overheads.append((wall * workers - busy) / len(tasks))
            shares.append(100.0 * (wall * workers - busy) / busy)
            lost.append(100.0 * (1.0 - busy / (wall * workers)))
            worker_rates.append(traj_steps / busy)
        per_worker[label] = statistics.median(worker_rates)
        losses[label] = statistics.median(lost)
        rows.append(f'| {label} | {spread(walls, ".2f")} | {spread(rates, ",.3g")} | '
                    f'{spread(worker_rates, ",.3g")} | {spread(overheads, ".3f")} | '
                    f'{spread(shares, ".1f")} | {spread(lost, ".1f")} |')
    out += ['| where | wall [s] | trajectory-steps/s | per worker, in its tasks | '
            'overhead per task [s] | overhead per task [% of a task] | lost to the engine '
            '[%] |', '|---|---|---|---|---|---|---|', *rows, '']
    batch_ns = 1e9 / per_worker['in process (--jobs 1)']
    scalar_ns = 1e9 / statistics.median(scalar)
    out.append(f'Engine start-up (cluster up, workers checked): {spread(startup, ".2f")} s. '
               f'Scalar `simulate`: {spread(scalar, ",.0f")} steps/s, {scalar_ns:,.0f} ns per '
               f'step against {batch_ns:,.0f} ns per trajectory-step in a batch task '
               f'({scalar_ns / batch_ns:.0f} x less).\n')

    two = 'LocalCluster, 2 workers (--jobs 2)'
    horizon = steps_for_orbits(plant, CAMPAIGN_ORBITS)
    work = CAMPAIGN * horizon
    out += [f'Projected: {CAMPAIGN:,} trajectories x {horizon:,} steps ({CAMPAIGN_ORBITS:g} '
            f'orbits) = {work:.3g} trajectory-steps, in {-(-CAMPAIGN // TASK_TRAJECTORIES)} '
            f'tasks, at the 2-worker run\'s per-worker rate ({per_worker[two]:,.3g}) and '
            f'loss ({losses[two]:.1f} %), one core per worker:\n',
            '| workers | projected time |', '|---|---|']
    for n in PROJECTED_WORKERS:
        seconds = work / (n * per_worker[two] * (1.0 - losses[two] / 100.0))
        out.append(f'| {n} | {seconds / 3600:.2f} h ({seconds:,.0f} s) |')
    out.append(f'\n_Took {time.monotonic() - began:.0f} s; load average at the end '
               f'{load()}._')
    print('\n'.join(out))


if __name__ == '__main__':
    main()
