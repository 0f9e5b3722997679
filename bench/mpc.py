"""Law mpc's cost (issue 26): the first search, each re-plan's solve, the offline run.

    ./dev python bench/mpc.py [--params-file config/mpc.yaml] [--orbits 2.5] [--bound 0.932]

Runs ``simulate`` of law mpc (the planner of :mod:`tether_controller.law.mpc`, as the
controller node runs it in lockstep) and prints Markdown (the BENCHMARKS.md section): the
wall time of the whole offline run, of the first search, the median / p99 / max of the
re-plans' solve times (against half the control period, the issue's realtime budget), the
plans taken and rejected, and the orbits to the terminal box against ``--bound``. Nothing
here asserts a speed.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', type=Path, default=ROOT / 'config' / 'mpc.yaml')
    parser.add_argument('--orbits', type=float, default=2.5)
    parser.add_argument('--bound', type=float, default=0.932,
                        help='the case\'s time-optimal orbits (tether-hil optimal)')
    args = parser.parse_args()
    from tether_controller.law import derive
    from tether_controller.law.mpc import MpcPlanner
    from tether_controller.params import load_controller_config
    from tether_hil.offline.loop import simulate, steps_for_orbits
    from tether_hil.offline.metrics import summarize
    from tether_sim.params import load_plant_config

    plant = load_plant_config(args.params_file)
    law = derive(load_controller_config(args.params_file))
    planner = MpcPlanner(law)
    load = os.getloadavg()
    start = time.perf_counter()
    traj = simulate(plant, law, steps_for_orbits(plant, args.orbits), None, planner.command)
    wall = time.perf_counter() - start
    summary = summarize(traj, law)
    solves = np.array(planner.stats.solve_seconds)
    reached = summary['orbits_to_target']
    print(f'`{args.params_file.name}`, {args.orbits:g} orbits, load average (1/5/15 min) at '
          f'the start {load[0]:.2f}/{load[1]:.2f}/{load[2]:.2f}, '
          f'{time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}\n')
    print('| what | measured |\n|---|---|')
    print(f'| offline simulate, wall | {wall:.1f} s |')
    print(f'| first search (optimal\'s, one guess) | {planner.stats.search_seconds:.1f} s, '
          f'N* = {planner.stats.horizon_steps} periods |')
    if solves.size:
        print(f'| re-plan solve: median / p99 / max | {np.median(solves):.2f} / '
              f'{np.percentile(solves, 99):.2f} / {solves.max():.2f} s '
              f'({solves.size} solves; half the period: {0.5 * plant.control_period:g} s) |')
    print(f'| plans taken / rejected | {planner.stats.plans} / {planner.stats.rejected} |')
    print(f'| orbits to the box (ratio to {args.bound:g}) | '
          + ('not reached' if reached is None else f'{reached:.3f} ({reached / args.bound:.3f})')
          + ' |')


if __name__ == '__main__':
    main()
