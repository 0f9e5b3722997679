"""Real-time period keeping at a physics rate: the plant's loop thread against the former
rclpy-timer design, at 100 Hz and 1 kHz, one run each.

    ./dev python bench/realtime_loop.py                # 20 s per case, a markdown table
    ./dev python bench/realtime_loop.py --seconds 60 --json /tmp/rt.json

Each case runs the rig as ``tether-hil run`` does (recorder, controller, plant; realtime,
``time_scale`` 1, ``control_period`` 10 ms: a 100 Hz controller on its own clock), the plant
at ``plant_rate`` R for ``seconds`` of wall time (``stop_after_steps``), in one of three
designs:

``timer``
    ``bench/timer_plant.py``: the steps in an rclpy steady timer of the executor (the
    plant before the loop thread);
``thread``
    the plant node: a loop thread on absolute deadlines, sleep then busy-wait
    (:mod:`tether_sim.loop`), normal scheduling;
``thread + SCHED_FIFO``
    the same with ``realtime_priority: 50`` (SCHED_FIFO and mlockall, when granted).

The period error is ``|t_k - t_{k-1} - 1/R|`` between consecutive states' DDS source
timestamps as the bag recorded them (stamped at publish, in the plant's loop), after the
first second; overruns are the plant's own count (a step more than one period late). Beside
it, where the error comes from: the loop's own period error between step starts (the
plant's ``period_err_p99_ms``), the time from /clock to the state (published one after the
other at the end of a step), and the loop's busy-wait margin with the latest wake-up it saw
(``spin_margin_ms``, ``wake_late_max_ms``: :class:`tether_sim.loop.SpinMargin`).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))  # ./dev sets PYTHONSAFEPATH
from common import BENCH_DIR, DEFAULT_PARAMS, NS_PER_S, BenchError, start  # noqa: E402
from rig import node_args, publish_times, stop_rig  # noqa: E402

from tether_hil.bag import read_bag  # noqa: E402
from tether_hil.analysis.replay.record import run_from_bag  # noqa: E402
from tether_rig.names import PLANT_NODE, ROS_PARAMETERS, SHARED_SECTION  # noqa: E402
from tether_rig.params import read_params_file  # noqa: E402

RATES = (100.0, 1000.0)  # [Hz]
DESIGNS = {'timer': (str(BENCH_DIR / 'timer_plant.py'), 0),
           'thread': ('-m tether_sim.node', 0),
           'thread + SCHED_FIFO': ('-m tether_sim.node', 50)}
CONTROL_PERIOD = 0.01  # [s]: a 100 Hz controller
WARMUP_S = 1.0
TARGET_P99_MS = {100.0: 0.5, 1000.0: 1.0}
CASES = tuple((design, rate) for rate in RATES for design in DESIGNS)
DESCRIPTION = (  # the BENCHMARKS.md section's text (bench/run.py)
    'Each case runs the rig as `tether-hil run` does (recorder, controller, plant; '
    '`mode: realtime`, `time_scale` 1, `control_period` 10 ms: a 100 Hz controller on its '
    'own clock), the plant at `plant_rate` R for the given wall time (`stop_after_steps`), '
    'in one of three designs: **timer**, `bench/timer_plant.py`, the steps in an rclpy '
    'steady timer of the executor (the plant before the loop thread); **thread**, the plant '
    'node: a loop thread on absolute deadlines, sleep then busy-wait (`tether_sim/loop.py`), '
    'normal scheduling; **thread + SCHED_FIFO**, the same with `realtime_priority: 50` '
    '(SCHED_FIFO and mlockall for the loop, SCHED_FIFO 49 for the plant\'s other threads). The '
    'period error is |t_k - t_(k-1) - 1/R| between consecutive states\' DDS source '
    'timestamps as the bag recorded them (stamped at publish, in the loop), after the first '
    'second; overruns are the plant\'s own count (a step more than one period late, the '
    'schedule then re-anchored). Where the error comes from: the loop\'s own period error '
    'between step starts (the plant\'s `period_err_p99_ms`), the time from /clock to the '
    'state (published one after the other at the end of the step), and the loop\'s adaptive '
    'busy-wait margin with the latest wake-up it saw (`spin_margin_ms`, `wake_late_max_ms`). '
    'One run per case; re-run with '
    '`./dev python bench/realtime_loop.py --seconds 20`.\n\n')
START_TIMEOUT_S = 60.0


def params_for(work: Path, rate: float, priority: int, steps: int) -> Path:
    sections = read_params_file(DEFAULT_PARAMS)
    sections[SHARED_SECTION] = {**sections.get(SHARED_SECTION, {}), 'mode': 'realtime',
                                'time_scale': 1.0, 'control_period': CONTROL_PERIOD}
    sections[PLANT_NODE] = sections.get(PLANT_NODE, {}) | {
        'plant_rate': rate, 'realtime_priority': priority, 'stop_after_steps': steps,
        'command_timeout': 1.0}
    work.mkdir(parents=True, exist_ok=True)
    path = work / 'params.yaml'
    path.write_text(yaml.safe_dump({name: {ROS_PARAMETERS: values}
                                    for name, values in sections.items()}, sort_keys=False))
    return path


def run_case(work: Path, design: str, rate: float, seconds: float) -> dict:
    runner, priority = DESIGNS[design]
    steps = round((seconds + WARMUP_S) * rate)
    params = params_for(work, rate, priority, steps)
    bag_dir = work / 'bag'
    log_dir = work / 'logs'
    children = []
    try:
        for name, module in (('recorder', '-m tether_hil.rig.recorder'),
                             ('controller', '-m tether_controller.node'),
                             ('plant', runner)):
            extra = ['-p', 'wait_for_subscribers:=2'] if name == 'plant' else []
            children.append(start(name, module.split() + node_args(name, params, bag_dir, extra),
                                  log_dir, node=True))
        plant = children[-1]
        deadline = time.monotonic() + START_TIMEOUT_S + 5.0 * (seconds + WARMUP_S)
        while plant.exited() is None:
            if time.monotonic() > deadline:
                raise BenchError(f'{design} {rate:g} Hz: the plant did not finish '
                                 f'{steps} steps in time:\n{plant.tail()}')
            for c in children[:-1]:
                if c.exited() is not None:
                    raise BenchError(f'{c.name} exited early:\n{c.tail()}')
            time.sleep(0.1)
        if plant.exited() != 0:
            raise BenchError(f'{design} {rate:g} Hz: the plant exited with {plant.exited()}:\n'
                             f'{plant.tail()}')
    finally:
        stop_rig(children)
    sent = publish_times(bag_dir, '/tether/state')
    warm = int(WARMUP_S * rate)
    if sent.size < warm + 3:
        raise BenchError(f'{design} {rate:g} Hz: only {sent.size} states recorded')
    period_ns = NS_PER_S / rate
    err_ms = np.abs(np.diff(sent[warm:]) - period_ns) / 1e6
    status = run_from_bag(read_bag(bag_dir)).statuses.get(PLANT_NODE, {})
    clock = publish_times(bag_dir, '/clock')
    n = min(clock.size, sent.size)  # /clock goes out just before each state
    after_clock_ms = (sent[warm:n] - clock[warm:n]) / 1e6
    wall = (sent[-1] - sent[warm]) / NS_PER_S
    return {'design': design, 'rate_hz': rate, 'steps': int(sent.size - 1 - warm),
            'steps_per_s': float((sent.size - 1 - warm) / wall),
            'p50_ms': float(np.percentile(err_ms, 50)),
            'p99_ms': float(np.percentile(err_ms, 99)), 'max_ms': float(err_ms.max()),
            'overruns': int(status.get('overruns', -1)),
            'plant_p99_ms': float(status.get('period_err_p99_ms', float('nan'))),
            'clock_to_state_p99_ms': float(np.percentile(after_clock_ms, 99)),
            'spin_margin_ms': float(status.get('spin_margin_ms', float('nan'))),
            'wake_late_max_ms': float(status.get('wake_late_max_ms', float('nan'))),
            'scheduling': str(status.get('scheduling', '?'))}


def table(rows: list[dict]) -> str:
    out = ['| rate | design | steps/s | period error p50 / p99 / max [ms] | overruns | '
           'p99 target | loop: step starts p99 [ms] | /clock to state p99 [ms] | '
           'busy-wait margin / latest wake-up [ms] | scheduling |',
           '|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        target = TARGET_P99_MS[r['rate_hz']]
        met = 'met' if r['p99_ms'] < target else 'missed'
        out.append(f'| {r["rate_hz"]:g} Hz | {r["design"]} | {r["steps_per_s"]:,.0f} | '
                   f'{r["p50_ms"]:.3f} / {r["p99_ms"]:.3f} / {r["max_ms"]:.1f} | '
                   f'{r["overruns"]} | < {target:g} ms: {met} | {r["plant_p99_ms"]:.3f} | '
                   f'{r["clock_to_state_p99_ms"]:.3f} | {r["spin_margin_ms"]:.2f} / '
                   f'{r["wake_late_max_ms"]:.2f} | {r["scheduling"]} |')
    return '\n'.join(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='measured per case [s]')
    parser.add_argument('--json', type=Path, help='also write the rows as JSON')
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix='realtime_loop_') as tmp:
        for design, rate in CASES:
            print(f'realtime_loop: {design} at {rate:g} Hz, {args.seconds:g} s',
                  file=sys.stderr)
            rows.append(run_case(Path(tmp) / f'case{len(rows)}', design, rate, args.seconds))
    load = ', '.join(f'{x:.2f}' for x in os.getloadavg())
    print(f'load average before the report: {load}\n')
    print(table(rows))
    if args.json is not None:
        args.json.write_text(json.dumps({'load': load, 'rows': rows}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
