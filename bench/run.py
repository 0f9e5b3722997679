"""Run every tether_hil benchmark and write BENCHMARKS.md.

    ./dev python bench/run.py            # full figures into BENCHMARKS.md (~45 min)
    ./dev python bench/run.py --quick    # smoke run (< 1 min) into a temporary file

Each figure is min / median / max over its repeats; nothing is asserted about absolute
times. The exit status is 0 when every benchmark produced its figures and 1 when one
failed (its error is in the report, the others still run). Targets missed are reported,
not failed.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # ./dev sets PYTHONSAFEPATH

import common  # noqa: E402
import realtime_loop  # noqa: E402
from common import REPO, BenchError, Spread  # noqa: E402

from tether_hil.rig import ros_env  # noqa: E402

# before rig imports rclpy: this process joins the children's domain
ros_env.isolate_this_process()

import micro  # noqa: E402
import rig  # noqa: E402

FINDINGS = common.BENCH_DIR / 'FINDINGS.md'  # hand-written reading of the figures
TARGET_RATIO = 0.8
TARGET_OFFLINE = 50_000.0  # steps/s
TARGET_RSS_GROWTH = 10 * 2 ** 20  # bytes after warm-up
MB = 2 ** 20


@dataclass(frozen=True)
class Plan:
    """How much of everything to run."""

    repeats: int  # of the loop, start-up and real-time figures
    loop_rows: tuple[str, ...]  # of LOOPS; 'tether-hil run' is skipped while it is missing
    loop_steps: int
    loop_warmup: int
    loop_timeout_s: float
    realtime_s: float
    micro_number: int
    micro_repeat: int
    offline_steps: int
    long_steps: int
    long_warmup_s: float
    rss_period_s: float
    rate_cases: tuple[tuple[str, float], ...] = ()  # (design, plant_rate) of realtime_loop
    rate_s: float = 20.0  # measured per case


CLI_ROW = 'tether-hil run'
IN_PROCESS_ROW = 'tether-hil run --recording in-process'
FLOOR_ROW = 'ping-pong'
RIG_ROW = 'plant + controller + recorder'  # the nodes started by the bench itself
LOOPS: dict[str, Callable[..., rig.LoopResult]] = {  # (params, work, steps, warmup, timeout)
    FLOOR_ROW: lambda *a: rig.pingpong(*a, clock=False, record=False),
    'ping-pong + /clock': lambda *a: rig.pingpong(*a, clock=True, record=False),
    'ping-pong + recorder': lambda *a: rig.pingpong(*a, clock=False, record=True),
    'ping-pong + /clock + recorder': lambda *a: rig.pingpong(*a, clock=True, record=True),
    'plant + controller': lambda *a: rig.lockstep_nodes(*a[:4], False, a[4]),
    'plant + controller, use_sim_time off': lambda *a: rig.lockstep_nodes(
        *a[:4], False, a[4], sim_time=False),
    RIG_ROW: lambda *a: rig.lockstep_nodes(*a[:4], True, a[4]),
    'plant + controller + recorder, use_sim_time off': lambda *a: rig.lockstep_nodes(
        *a[:4], True, a[4], sim_time=False),
    'ping-pong, EventsExecutor': lambda *a: rig.pingpong(*a, clock=False, record=False,
                                                         events=True),
    'ping-pong + /clock, EventsExecutor': lambda *a: rig.pingpong(*a, clock=True,
                                                                  record=False, events=True),
    'plant + controller, EventsExecutor': lambda *a: rig.lockstep_nodes(
        *a[:4], False, a[4], events=True),
    'ping-pong, no QoS event handlers': lambda *a: rig.pingpong(*a, clock=False, record=False,
                                                                bare=True),
    'plant + controller, no QoS event handlers': lambda *a: rig.lockstep_nodes(
        *a[:4], False, a[4], bare=True),
    'plant + controller + recorder, no QoS event handlers': lambda *a: rig.lockstep_nodes(
        *a[:4], True, a[4], bare=True),
    'plant + controller + recorder in the plant\'s process': lambda *a: rig.lockstep_nodes(
        *a[:4], True, a[4], in_process=True),
    'plant + controller + recorder in the plant\'s process, EventsExecutor':
        lambda *a: rig.lockstep_nodes(*a[:4], True, a[4], in_process=True, events=True),
    CLI_ROW: lambda *a: rig.lockstep_cli(*a),
    IN_PROCESS_ROW: lambda *a: rig.lockstep_cli(*a, recording='in-process'),
}

QUICK = Plan(repeats=1, loop_rows=(FLOOR_ROW, RIG_ROW, CLI_ROW), loop_steps=1000,
             loop_warmup=200, loop_timeout_s=60.0,
             realtime_s=3.0, micro_number=2000, micro_repeat=3, offline_steps=5000,
             long_steps=2000, long_warmup_s=0.5, rss_period_s=0.25,
             rate_cases=(('thread + SCHED_FIFO', 1000.0),), rate_s=2.0)
FULL = Plan(repeats=3, loop_rows=tuple(LOOPS), loop_steps=10_000, loop_warmup=1000,
            loop_timeout_s=300.0,
            realtime_s=60.0, micro_number=20_000, micro_repeat=7, offline_steps=100_000,
            long_steps=1_000_000, long_warmup_s=120.0, rss_period_s=rig.RSS_PERIOD_S,
            rate_cases=realtime_loop.CASES, rate_s=60.0)


def say(text: str) -> None:
    print(f'bench: {text}', file=sys.stderr, flush=True)


def load() -> str:
    return Path('/proc/loadavg').read_text().split()[0]


class Report:
    """Markdown sections in order, plus the failures and the target verdicts."""

    def __init__(self) -> None:
        self.sections: list[str] = []
        self.failures: list[str] = []
        self.targets: list[tuple[str, str, str, str]] = []  # target, measured, verdict, why
        self.figures: dict[str, dict[str, float]] = {}  # group -> name -> median (> 0)

    def figure(self, group: str, name: str, value: float) -> None:
        """A figure that is positive by nature (a rate, a time, a size), for --json."""
        self.figures.setdefault(group, {})[name] = float(value)

    def run(self, title: str, body: Callable[[], str]) -> None:
        say(f'{title} (load average {load()})')
        start = time.monotonic()
        try:
            text = body()
        except (BenchError, OSError, ValueError, RuntimeError) as err:
            self.failures.append(f'{title}: {err}')
            text = f'**Failed:** {err}\n\n```\n{traceback.format_exc()}```\n'
        took = time.monotonic() - start
        say(f'{title}: done in {took:.0f} s')
        self.sections.append(f'## {title}\n\n{text}\n_Took {took:.0f} s; 1-minute load '
                             f'average at the end {load()}._\n')

    def target(self, name: str, measured: str, met: bool, why: str = '') -> None:
        self.targets.append((name, measured, 'met' if met else '**missed**', why))


def table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(str(c) for c in row) + ' |' for row in rows]
    return '\n'.join(lines) + '\n'


def us3(values: list[float]) -> str:
    return ' / '.join(f'{v:,.0f}' for v in values)


# --- 1: lockstep loop vs raw rclpy ----------------------------------------------------

def loops(plan: Plan, params: Path, work: Path, report: Report) -> str:
    names = list(plan.loop_rows)
    args = (params, plan.loop_steps, plan.loop_warmup, plan.loop_timeout_s)
    results: dict[str, list[rig.LoopResult]] = {name: [] for name in names}
    errors: dict[str, str] = {}  # what-if rows that failed: reported, the others still run
    official = CLI_ROW
    for r in range(plan.repeats):  # interleaved, so a change of machine load hits every row
        for i, name in enumerate(names):
            if name in errors:
                continue
            say(f'  loop {name}, repeat {r + 1}/{plan.repeats}')
            try:
                results[name].append(LOOPS[name](args[0], work / f'loop{i}_{r}', *args[1:]))
            except BenchError as err:
                if name in (FLOOR_ROW, official):
                    raise
                errors[name] = str(err).splitlines()[0]
                say(f'  loop {name} failed: {errors[name]}')
    for name in errors:
        del results[name]
    floor = Spread.of([x.steps_per_s for x in results[FLOOR_ROW]])
    rows = []
    for name, res in results.items():
        rate = Spread.of([x.steps_per_s for x in res])
        periods = np.median([x.period_us for x in res if x.period_us], axis=0) \
            if any(x.period_us for x in res) else None
        cpu = {k: float(np.median([x.cpu_us_per_step[k] for x in res]))
               for k in res[0].cpu_us_per_step}
        notes = sorted({x.note for x in res if x.note})
        report.figure('lockstep', f'{name}: steps/s', rate.median)
        rows.append([name, rate.fmt(), f'{rate.median / floor.median:.2f}',
                     us3(list(periods)) if periods is not None else 'n/a',
                     ', '.join(f'{k} {v:,.0f}' for k, v in cpu.items()) or 'n/a',
                     '; '.join(notes)])
    ratio = Spread.of([x.steps_per_s for x in results[official]]).median / floor.median
    report.figure('lockstep', 'ratio', ratio)
    report.target('lockstep: tether-hil run / bare rclpy ping-pong >= 0.8',
                  f'{ratio:.2f}', ratio >= TARGET_RATIO,
                  'see "Lockstep loop": CPU per step; /clock and the recorder' if
                  ratio < TARGET_RATIO else '')
    steps_note = (f'{plan.loop_steps:,} timed steps after {plan.loop_warmup:,} warm-up steps '
                  f'per repeat, {plan.repeats} repeat(s), rows interleaved.')
    how = ('`tether-hil run` is `python -m tether_hil.cli run --params-file '
           'config/default.yaml --orbits X --bag DIR`; its rate is from the bag\'s state '
           'publish times.')
    return (f'{steps_note} {how}\n\n'
            + table(['loop', 'steps/s (min / **median** / max)', 'ratio to ping-pong',
                     'period p50 / p99 / max [us]', 'CPU per step [us] (median)', 'notes'],
                    rows)
            + ''.join(f'\n**{name} failed** (row left out): {err}\n'
                      for name, err in errors.items())
            + '\n' + LOOP_NOTES)


LOOP_NOTES = """\
* **ping-pong**: `bench/pingpong.py`, two processes, `sensor_msgs/JointState` both ways on
  the rig's topics (state-shaped and command-shaped messages, reused), `rig_qos()`,
  SingleThreadedExecutor, the reply published from the receive callback: the floor the
  middleware sets. **+ /clock**: ping also publishes `/clock` before each state and pong
  runs with `use_sim_time`, as the rig does. **+ recorder**: the real recorder node
  records the ping-pong topics (with `use_sim_time` when there is a `/clock`).
* **plant + controller** (+ **recorder**): the nodes with `tether-hil run`'s arguments
  (controller and recorder with `use_sim_time`); rate from the plant's `/diagnostics` step
  counts (no recorder) or from the bag's state publish times. **use_sim_time off** is a
  what-if with parameters only: controller and recorder on the wall clock, so no node
  takes `/clock` (the plant still publishes it and the recorder still records it).
* **EventsExecutor**: a what-if with the same code: each process under
  `bench/whatif.py --events`, which puts rclpy's C++ `rclpy.experimental.EventsExecutor` in
  place of `SingleThreadedExecutor` (floor and rig alike). Without the recorder: its raw
  subscriptions fail under that executor here (`SystemError: null argument to internal
  routine` in `spin_once`).
* **no QoS event handlers**: a what-if with the same code: `bench/whatif.py --bare`
  creates every publisher and subscription (ping-pong and nodes alike) with
  `event_callbacks=...EventCallbacks(use_default_callbacks=False)`, so rclpy adds no
  incompatible-QoS/-type handlers, each a waitable that SingleThreadedExecutor walks on
  every wait.
* period: round trip (ping-pong) or state-to-state publish interval (from the bag).
  CPU per step: user + system time of each process over the timed steps (/proc/PID/stat),
  DDS threads included. In lockstep the loop's processes mostly take turns, so the period
  is close to the sum of their CPU per step plus wake-ups; on 2 cores a recorder competes
  with them for the CPU.
"""


# --- 2 and 3: in-process figures ------------------------------------------------------

def offline(plan: Plan, params: Path, report: Report) -> str:
    result = micro.offline(params, plan.offline_steps, plan.micro_repeat)
    median = result.steps_per_s.median
    report.figure('offline', 'steps/s', median)
    report.figure('offline', 'orbits/min', result.orbits_per_min.median)
    report.target('offline simulate >= 50,000 steps/s (one core)', f'{median:,.0f}',
                  median >= TARGET_OFFLINE,
                  '' if median >= TARGET_OFFLINE else 'see "Offline simulation": profile')
    rows = [[f'`{fn}`', f'{calls:,}', f'{tot:.3f}', f'{100 * tot / result.profile_total_s:.0f} %',
             f'{cum:.3f}'] for fn, calls, tot, cum in result.profile]
    return (f'`tether_hil.offline.loop.simulate` on config/default.yaml, {result.steps:,} steps '
            f'per repeat, {plan.micro_repeat} repeats.\n\n'
            + table(['figure', 'min / **median** / max'],
                    [['closed-loop steps/s', result.steps_per_s.fmt()],
                     ['orbits per minute (control period 5 s)', result.orbits_per_min.fmt()]])
            + f'\ncProfile of one run ({result.profile_total_s:.2f} s under the profiler, '
            'which slows it about 2x), top functions by own time:\n\n'
            + table(['function', 'calls', 'own s', 'share', 'cumulative s'], rows))


def step_costs(plan: Plan, params: Path, report: Report) -> str:
    costs = micro.step_costs(params, plan.micro_number, plan.micro_repeat)
    written = micro.bag_write(plan.micro_repeat)
    for name, spread in costs.items():
        report.figure('step_costs', f'{name} [us]', spread.median)
    report.figure('step_costs', 'BagWriter.write [us]', written.us_per_message.median)
    rows = [[f'`{name}`', spread.fmt(2)] for name, spread in costs.items()]
    rows.append(['`BagWriter.write` (one state message)', written.us_per_message.fmt(2)])
    return (f'Microseconds per call: {plan.micro_number:,} calls per repeat, '
            f'{plan.micro_repeat} repeats (`timeit`).\n\n'
            + table(['call', 'us per call (min / **median** / max)'], rows)
            + f'\nBag write: {micro.BAG_MESSAGES:,} state messages of {written.cdr_bytes} CDR '
            f'bytes per repeat into a fresh bag (zstd chunks, flushes every 0.5 s): '
            f'{written.payload_mb_per_s.fmt()} MB/s of payload, '
            f'{written.file_bytes_per_message:.1f} file bytes per message.\n')


# --- 4: real time ---------------------------------------------------------------------

def realtime(plan: Plan, params: Path, work: Path, report: Report) -> str:
    rows = []
    for period in (0.010, 0.001):
        res = []
        for r in range(plan.repeats):
            say(f'  realtime {period * 1e3:g} ms, repeat {r + 1}/{plan.repeats}')
            res.append(rig.realtime(params, work / f'rt{period}_{r}', period, plan.realtime_s))
        for label, key in (('plant publish', 'source_period_us'),
                           ('subscriber receive', 'receive_period_us')):
            p = [Spread.of([getattr(x, key)[i] / 1e3 for x in res]) for i in range(3)]
            rows.append([f'{period * 1e3:g} ms', label, p[0].fmt(), p[1].fmt(), p[2].fmt(),
                         Spread.of([x.overruns for x in res]).fmt(),
                         Spread.of([x.late for x in res]).fmt(),
                         Spread.of([x.steps / x.seconds for x in res]).fmt()])
        rate = np.median([x.steps / x.seconds for x in res])
        label = f'{period * 1e3:g} ms'
        report.figure('realtime', f'{label}: steps/s', rate)
        for i, q in enumerate(('p50', 'p99', 'max')):
            report.figure('realtime', f'{label}: plant publish period {q} [ms]',
                          np.median([x.source_period_us[i] / 1e3 for x in res]))
        report.target(f'realtime {period * 1e3:g} ms: keeps the rate',
                      f'{rate:,.0f} steps/s of {1 / period:,.0f}', rate >= 0.99 / period,
                      '' if rate >= 0.99 / period else 'see "Real-time period keeping"')
    return (f'The three nodes (as `tether-hil run`), plant `mode: realtime` with '
            f'`time_scale` = control_period / wall period (given in a second params file: a '
            f'`-p` override loses against the file\'s `tether_plant` section), '
            f'{plan.realtime_s:g} s per repeat after one second of warm-up, '
            f'{plan.repeats} repeat(s). The bench\'s monitor node subscribes to '
            '`tether/state`: "plant publish" is the interval between DDS source timestamps '
            '(the plant\'s timer as published), "subscriber receive" between the monitor\'s '
            'callbacks.\n\n'
            + table(['wall period', 'measured at', 'p50 [ms]', 'p99 [ms]', 'max [ms]',
                     'overruns (plant)', 'periods > 1.5x', 'steps/s'], rows)
            + '\nOverruns: the plant\'s own count (`/diagnostics`, a tick starting more than '
            'one period late; it then re-anchors its schedule) over the window.\n')


def realtime_rate(plan: Plan, work: Path, report: Report) -> str:
    rows = []
    for design, rate in plan.rate_cases:
        say(f'  {design} at {rate:g} Hz')
        rows.append(realtime_loop.run_case(work / f'rate_{len(rows)}', design, rate,
                                           plan.rate_s))
        row = rows[-1]
        for q in ('p50', 'p99', 'max'):
            report.figure('realtime_rate', f'{design} {rate:g} Hz: period error {q} [ms]',
                          max(row[f'{q}_ms'], 1e-9))
        target = realtime_loop.TARGET_P99_MS[rate]
        report.target(f'plant_rate {rate:g} Hz, {design}: period p99 error < {target:g} ms',
                      f'{row["p99_ms"]:.3f} ms', row['p99_ms'] < target,
                      '' if row['p99_ms'] < target else 'see "Real time at a physics rate"')
    return (realtime_loop.DESCRIPTION + f'{plan.rate_s:g} s per case.\n\n'
            + realtime_loop.table(rows) + '\n')


# --- 5: scale and memory ----------------------------------------------------------------

def long_run(plan: Plan, params: Path, work: Path, report: Report) -> str:
    timeout = max(60.0, plan.long_steps / 100.0)  # 100 steps/s would be a broken rig
    res = rig.lockstep_cli(params, work / 'long', plan.long_steps, 0, timeout, True,
                           plan.rss_period_s)
    rows, worst = [], 0.0
    for name, samples in res.rss.items():
        t = np.array([s[0] for s in samples])
        rss = np.array([s[1] for s in samples], dtype=float)
        after = t >= plan.long_warmup_s
        if after.sum() < 3:
            raise BenchError(f'{name}: only {after.sum()} RSS samples after the warm-up')
        growth = rss[after][-1] - rss[after][0]
        slope = np.polyfit(t[after] / 3600.0, rss[after] / MB, 1)[0]
        worst = max(worst, growth)
        report.figure('memory', f'{name}: RSS at end [MB]', rss[-1] / MB)
        rows.append([name, f'{rss[after][0] / MB:.1f}', f'{rss[after][-1] / MB:.1f}',
                     f'{rss.max() / MB:.1f}', f'{growth / MB:+.2f}', f'{slope:+.2f}'])
    report.target('long run: RSS growth after warm-up < 10 MB per process',
                  f'{worst / MB:+.2f} MB (worst)', worst < TARGET_RSS_GROWTH)
    bag_bytes = res.bag_bytes or 0
    report.figure('memory', 'steps/s', res.steps_per_s)
    report.figure('memory', 'bag bytes per step', bag_bytes / res.steps)
    report.figure('memory', 'bag write [kB/s]', bag_bytes / res.wall_s / 1e3)
    return (f'{res.what}, lockstep, {res.steps:,} steps in {res.wall_s / 60:.1f} min '
            f'({res.steps_per_s:,.0f} steps/s; state period p50 / p99 / max '
            f'{us3(res.period_us or [])} us). VmRSS every {plan.rss_period_s:g} s; '
            f'warm-up = the first {plan.long_warmup_s:g} s.\n\n'
            + table(['process', 'RSS after warm-up [MB]', 'RSS at end [MB]', 'max [MB]',
                     'growth after warm-up [MB]', 'slope [MB/h]'], rows)
            + f'\nBag: {bag_bytes / MB:.1f} MB for {res.bag_messages:,} messages: '
            f'{bag_bytes / res.steps:.1f} bytes per step, '
            f'{bag_bytes / res.wall_s / 1e3:.1f} kB/s written at the loop\'s rate.\n'
            + (f'\nNote: {res.note}\n' if res.note else ''))


# --- 6: start-up ------------------------------------------------------------------------

def interpreter_ms(code: str, repeat: int) -> Spread:
    """Wall time of ``python -c code`` as a node starts it (the ROS wheels re-execute)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, '-c', code], check=True, env=dict(os.environ),
                       timeout=120)
        times.append(1e3 * (time.perf_counter() - start))
    return Spread.of(times)


def startup(plan: Plan, params: Path, work: Path, report: Report) -> str:
    n = plan.repeats
    res = [rig.startup(params, work / f'startup{r}') for r in range(n)]
    labels = {
        'plant_up': 'plant constructed (its first log line)',
        'controller_law': 'controller: law derived, node up (its "law:" line)',
        'first_state': 'first state published (its DDS source time)',
        'first_command': 'first command applied (plant: "stopped after 1 steps")',
    }
    rows = []
    for key, text in labels.items():
        spread = Spread.of([r[key] for r in res])
        report.figure('startup', f'{key} [ms]', spread.median)
        rows.append([text, spread.fmt()])
    rows += [
        ['in-process `derive()` of the default law',
         micro.derivation_ms(params, plan.micro_repeat).fmt(2)],
        ['`python -c "pass"` (with the ROS wheels\' re-exec)', interpreter_ms('pass', n).fmt()],
        ['`python -c "import rclpy"`', interpreter_ms('import rclpy', n).fmt()],
        ['`python -c "import tether_controller.node"`',
         interpreter_ms('import tether_controller.node', n).fmt()],
    ]
    return (f'Milliseconds from spawning the controller and the plant together (no recorder), '
            f'{n} repeats.\n\n' + table(['milestone', 'ms (min / **median** / max)'], rows)
            + '\nThe plant holds state 0 until the controller subscribes; DDS discovery '
            'between the two processes sits between "node up" and "first state".\n')


# --- the document -----------------------------------------------------------------------

def header(plan: Plan, quick: bool, started: str, commit: str, load_start: str) -> str:
    facts = common.machine()
    rows = [[k, v] for k, v in facts.items()]
    rows += [['date (UTC)', started], ['git commit (at the start)', commit],
             ['mode', 'quick (smoke figures)' if quick else 'full'],
             ['1-minute load average at the start', load_start]]
    return ('# Benchmarks\n\n'
            'Written by `./dev python bench/run.py` (full, ~45 min; `--quick` for a '
            'smoke run in under a minute). Figures are **min / median / max** over '
            'the repeats given in each section; the median is in bold.\n\n'
            + table(['machine', ''], rows))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true',
                        help='small counts, no long run: a smoke test in under a minute')
    parser.add_argument('-o', '--output', type=Path, default=None,
                        help='report file (default: BENCHMARKS.md at the repository root; '
                             'with --quick, a file in the temporary directory)')
    parser.add_argument('--json', type=Path, default=None,
                        help='also write the median figures, group -> name -> value, here')
    parser.add_argument('--params-file', type=Path, default=common.DEFAULT_PARAMS,
                        help='the rig configuration (default: config/default.yaml)')
    args = parser.parse_args()
    plan = QUICK if args.quick else FULL
    output = args.output or (Path(tempfile.gettempdir()) / 'tether_hil_BENCHMARKS_quick.md'
                             if args.quick else REPO / 'BENCHMARKS.md')
    params = args.params_file.resolve()
    started = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M')
    load_start, commit = load(), common.git_commit()
    work = Path(tempfile.mkdtemp(prefix='tether_bench_'))
    say(f'{"quick" if args.quick else "full"} run, work folder {work}, report {output}')
    report = Report()
    report.run('Lockstep loop vs raw rclpy', lambda: loops(plan, params, work, report))
    report.run('Offline simulation speed', lambda: offline(plan, params, report))
    report.run('Per-step costs', lambda: step_costs(plan, params, report))
    report.run('Real-time period keeping', lambda: realtime(plan, params, work, report))
    report.run('Real time at a physics rate', lambda: realtime_rate(plan, work, report))
    report.run('Scale and memory', lambda: long_run(plan, params, work, report))
    report.run('Start-up', lambda: startup(plan, params, work, report))
    targets = table(['target', 'measured (median)', 'verdict', 'where to look'],
                    [list(t) for t in report.targets])
    failures = ''.join(f'* {f}\n' for f in report.failures)
    text = (header(plan, args.quick, started, commit, load_start) + '\n## Targets\n\n' + targets
            + (f'\n**Benchmarks that failed:**\n\n{failures}' if failures else '') + '\n'
            + '\n'.join(report.sections) + '\n' + FINDINGS.read_text())
    output.write_text(text)
    say(f'wrote {output}')
    if args.json is not None:
        args.json.write_text(json.dumps({'mode': 'quick' if args.quick else 'full',
                                         'failures': report.failures,
                                         'figures': report.figures}, indent=1))
    if report.failures:
        say(f'{len(report.failures)} benchmark(s) failed; logs kept in {work}')
        return 1
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
