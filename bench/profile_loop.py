"""Where the lockstep loop's time goes: cProfile of the rig's nodes, per step.

    ./dev python bench/profile_loop.py [--steps 20000] [--no-recorder] [--bare] [--top 12]

Starts the rig as :func:`rig.lockstep_nodes` does, each node under ``python -m cProfile``
(``--bare``: also under ``bench/whatif.py --bare``), runs ``--steps`` lockstep steps and
prints, per node, the Python time per step by place (rclpy's executor, the rest of rclpy,
this package, everything else) and the top functions by own time, in microseconds per step
(the whole process life divided by the steps, so start-up is included: about 0.3 s per
node, under 20 us per step at 20,000 steps).
cProfile slows Python code about twice; the shares are what to read.
"""
from __future__ import annotations

import argparse
import pstats
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # ./dev sets PYTHONSAFEPATH

import common  # noqa: E402

from tether_hil.rig import ros_env  # noqa: E402

ros_env.isolate_this_process()  # before rclpy is imported by rig

import rig  # noqa: E402

PLACES = (  # (label, test on the profiled function's file name), first match wins
    ('rclpy executor (executors.py, task.py)',
     lambda f: f.endswith(('rclpy/executors.py', 'rclpy/task.py'))),
    ('rclpy, other Python', lambda f: '/rclpy/' in f),
    ('tether_sim, tether_controller, tether_hil',
     lambda f: any(f'/{p}/' in f for p in ('tether_sim', 'tether_controller', 'tether_hil'))),
    ('C calls (publish, take, wait; builtins)', lambda f: f == '~'),
    ('other (imports, message classes, stdlib)', lambda f: True),
)


def place(filename: str) -> str:
    return next(label for label, test in PLACES if test(filename))


def node_profile(path: Path, steps: int, top: int) -> str:
    stats = pstats.Stats(str(path))
    by_place: dict[str, float] = {}
    rows = []
    for (filename, line, func), (_, calls, tottime, cumtime, _) in stats.stats.items():
        label = place(filename)
        by_place[label] = by_place.get(label, 0.0) + tottime
        where = f'{Path(filename).parent.name}/{Path(filename).name}:{line}' if line \
            else filename
        rows.append((tottime, f'`{func}` ({where})', calls))
    rows.sort(reverse=True)
    total = sum(by_place.values())
    out = [f'Python time per step {1e6 * total / steps:,.0f} us (under cProfile).', '',
           '| place | us per step | share |', '|---|---|---|']
    out += [f'| {label} | {1e6 * t / steps:,.1f} | {100 * t / total:.0f} % |'
            for label, t in sorted(by_place.items(), key=lambda kv: -kv[1])]
    out += ['', '| function (own time) | calls per step | us per step |', '|---|---|---|']
    out += [f'| {name} | {calls / steps:.2f} | {1e6 * t / steps:,.1f} |'
            for t, name, calls in rows[:top]]
    return '\n'.join(out) + '\n'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=20_000)
    parser.add_argument('--no-recorder', action='store_true')
    parser.add_argument('--bare', action='store_true',
                        help='the nodes without QoS event handlers (bench/whatif.py --bare)')
    parser.add_argument('--top', type=int, default=12)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix='tether_profile_'))
    result = rig.lockstep_nodes(common.DEFAULT_PARAMS, work, args.steps, 0,
                                not args.no_recorder, max(120.0, args.steps / 50.0),
                                profile_dir=work / 'prof', bare=args.bare)
    print(f'{result.what}: {args.steps:,} lockstep steps, {result.steps_per_s:,.0f} steps/s '
          'under cProfile; CPU per step [us]: '
          + ', '.join(f'{k} {v:,.0f}' for k, v in result.cpu_us_per_step.items()) + '\n')
    for prof in sorted((work / 'prof').glob('*.prof')):
        print(f'### {prof.stem}\n\n{node_profile(prof, args.steps, args.top)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
