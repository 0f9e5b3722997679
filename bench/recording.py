"""What recording costs the lockstep loop: the four loops side by side in one run.

    ./dev python bench/recording.py                # 3 interleaved repeats, ~5 min
    ./dev python bench/recording.py --quick        # one short repeat, under a minute
    ./dev python bench/recording.py --events       # also the EventsExecutor what-if

Rows (bench/run.py's, same code): the bare rclpy ping-pong (the floor), the ping-pong with
the rig's /clock (ping publishes it before each message, pong runs with ``use_sim_time``,
as plant and controller do), plant + controller
without a bag, ``tether-hil run`` with the recorder in its own process (``--recording
node``) and with the recorder in the plant's process (``--recording in-process``,
:mod:`tether_hil.rig.inprocess`). ``--events`` adds the in-process rig under
``bench/whatif.py --events`` (rclpy's EventsExecutor), each loop bounded by its timeout
and its processes stopped by PID. Prints the Markdown section (and ``-o FILE`` writes it)
with the ratios to the ping-pong and the load average; exit 1 if a row failed.
"""
from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # ./dev sets PYTHONSAFEPATH

import run  # noqa: E402  (isolates this process's ROS domain before rclpy is imported)
from common import DEFAULT_PARAMS, git_commit  # noqa: E402

CLOCK_FLOOR_ROW = 'ping-pong + /clock'  # the floor with the rig's /clock traffic (issue 5)
ROWS = (run.FLOOR_ROW, CLOCK_FLOOR_ROW, 'plant + controller', run.CLI_ROW, run.IN_PROCESS_ROW)
EVENTS_ROW = 'plant + controller + recorder in the plant\'s process, EventsExecutor'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='one short repeat')
    parser.add_argument('--events', action='store_true',
                        help='add the in-process rig under the EventsExecutor (what-if)')
    parser.add_argument('--repeats', type=int, default=None, help='interleaved repeats')
    parser.add_argument('-o', '--output', type=Path, default=None, help='write the section')
    parser.add_argument('--params-file', type=Path, default=DEFAULT_PARAMS)
    args = parser.parse_args()
    plan = dataclasses.replace(run.QUICK if args.quick else run.FULL,
                               loop_rows=ROWS + ((EVENTS_ROW,) if args.events else ()))
    if args.repeats is not None:
        plan = dataclasses.replace(plan, repeats=args.repeats)
    work = Path(tempfile.mkdtemp(prefix='tether_bench_recording_'))
    report = run.Report()
    load_start, commit = run.load(), git_commit()
    report.run('Recording cost: the lockstep loop with and without its bag',
               lambda: run.loops(plan, args.params_file.resolve(), work, report))
    ratios = report.figures.get('lockstep', {})
    floor = ratios.get(f'{run.FLOOR_ROW}: steps/s')
    clock_floor = ratios.get(f'{CLOCK_FLOOR_ROW}: steps/s')
    in_process = ratios.get(f'{run.IN_PROCESS_ROW}: steps/s')
    verdict = ''
    if floor and in_process:
        ratio = in_process / floor
        verdict = (f'\n**{run.IN_PROCESS_ROW} / ping-pong = {ratio:.2f}** (target >= '
                   f'{run.TARGET_RATIO:g}: {"met" if ratio >= run.TARGET_RATIO else "missed"}); '
                   f'`tether-hil run` (recorder process) / ping-pong = '
                   f'{ratios["ratio"]:.2f}.\n')
        if clock_floor:
            verdict += (f'Against the ping-pong with /clock: in-process '
                        f'{in_process / clock_floor:.2f}, recorder process '
                        f'{ratios["ratio"] * floor / clock_floor:.2f}.\n')
    text = (f'Commit {commit}, 1-minute load average at the start {load_start}.\n\n'
            + '\n'.join(report.sections) + verdict)
    print(text)
    if args.output is not None:
        args.output.write_text(text)
    if report.failures:
        print(f'bench: failed: {report.failures}; logs kept in {work}', file=sys.stderr)
        return 1
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
