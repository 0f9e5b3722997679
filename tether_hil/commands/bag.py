"""``tether-hil bag info|check|recover|plot``: inspect, check, recover and plot bags.

As ros2bag's ``command/bag.py``: one verb with sub-verbs, each a function below.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from tether_hil.commands.common import (EXIT_CHECK_FAILED, check_output_file, print_json,
                                        print_result)

HELP = 'inspect, check, recover and plot bags'


def info(args: argparse.Namespace) -> int:
    from tether_hil.bag import info as bag_info
    from tether_hil.present.bag_info import info_text
    from tether_hil.rig.node_params import NODE_SPECS

    result = bag_info(args.directory)
    if args.json:
        print_json(result)
    else:
        print(info_text(result, NODE_SPECS), end='')
    return 0


def check(args: argparse.Namespace) -> int:
    from tether_hil.analysis.replay.checks import check_bag

    report = check_bag(args.directory, progress('bag check'))
    if args.json:
        print_json(report.as_dict())
    else:
        print('\n'.join([f.line() for f in report.findings] + [report.summary_line()]))
    return 0 if report.ok else EXIT_CHECK_FAILED


def recover(args: argparse.Namespace) -> int:
    from tether_hil.bag import recover as bag_recover

    report = bag_recover(args.directory)
    title = (f'{args.directory} is healthy: nothing to recover, nothing changed'
             if report.healthy else f'recovered {args.directory}')
    print_result(report.as_dict(), args.json, title)
    return 0


def plot(args: argparse.Namespace) -> int:
    from tether_hil.present.bag_plot import plot_bag

    check_output_file(args.output, '-o', overwrite=args.overwrite)
    plot_bag(args.directory, args.output, progress=progress('bag plot'))
    print(f'wrote {args.output}')
    return 0


def progress(command: str):
    """Progress per phase of a bag tool, ``(label, unit) -> callback`` (stderr)."""
    from tether_hil.present.progress import progress_line

    return lambda label, unit: progress_line(f'{command}: {label}', unit=unit)


SUB_VERBS = {  # name: (function, help)
    'info': (info, 'topics, counts, parameters, law, platform'),
    'check': (check, 'replay checks; exit 0 only if all hold'),
    'recover': (recover, 'make a killed recording readable'),
    'plot': (plot, 'amplitude, theta, length and tension over orbits'),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest='bag_command', required=True)
    for name, (func, text) in SUB_VERBS.items():
        p = sub.add_parser(name, help=text, allow_abbrev=False)
        p.add_argument('directory', type=Path)
        if name == 'plot':
            p.add_argument('-o', '--output', type=Path, required=True,
                           help='PNG file to write')
            p.add_argument('--overwrite', action='store_true',
                           help='replace an existing PNG file')
        else:
            p.add_argument('--json', action='store_true', help='machine-readable output')
        p.set_defaults(bag_main=func)


def main(args: argparse.Namespace) -> int:
    return args.bag_main(args)
