"""``tether-hil bag info|check|report|recover|plot``: inspect, check, recover and plot bags.

As ros2bag's ``command/bag.py``: one verb with sub-verbs, each a function below.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from tether_hil.commands.common import (EXIT_CHECK_FAILED, check_output_file, finite_float,
                                        print_json, print_result)

HELP = 'inspect, check, recover and plot bags'


def info(args: argparse.Namespace) -> int:
    from tether_hil.analysis.replay.timeline import bag_changes
    from tether_hil.bag import info as bag_info
    from tether_hil.present.bag_info import info_text
    from tether_hil.rig.node_params import NODE_SPECS

    result = bag_info(args.directory)
    result['parameter_changes'] = bag_changes(args.directory, result['parameters'],
                                              result['namespace'])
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


def report(args: argparse.Namespace) -> int:
    from tether_hil.analysis.report_card import report_card

    card = report_card(args.directory, args.optimal)
    if args.json:
        print_json(card.as_dict())
    else:
        print('\n'.join(report_lines(card)))
    return 0


def report_lines(card) -> list[str]:
    """The report card as text, one figure a line."""
    def num(value, fmt: str = '.3g', none: str = 'never') -> str:
        return none if value is None else format(value, fmt)

    rtt = card.rtt_ms
    lines = [f'controller report card: {card.bag}',
             f'controller: {card.controller}' + (f' (law {card.law})' if card.law else '')
             + f', {card.mode}, command_seal {card.command_seal}',
             f'run: {card.states} states, {card.orbits:.4g} orbits',
             f'answers: {card.on_time} on time, {card.late} late, {card.missing} missing',
             'refused: ' + (', '.join(f'{n} {k.removesuffix("_commands")}'
                                      for k, n in card.refused.items() if n) or 'none')]
    lines += [f'  {k.removesuffix("_commands")}: {why}' for k, why in card.refused_why.items()]
    lines += ['round trip: ' + ('not recorded' if rtt is None else
                                f'p50 {rtt["p50"]:.3g} ms, p99 {rtt["p99"]:.3g} ms, max '
                                f'{rtt["max"]:.3g} ms ({rtt["count"]} commands)'),
              f'fail-safe steps: {num(card.fail_safe_steps, "d", "not recorded")}',
              f'tension saturation: {card.saturated_steps} steps at a band limit '
              f'({card.saturated_fraction:.1%}); {card.commands_outside_band} command(s) '
              'outside the band',
              f'amplitude: {card.initial_amplitude_deg:.4g} -> {card.final_amplitude_deg:.4g} '
              'deg',
              f'orbits to 1 deg: {num(card.orbits_to_1deg)}',
              f'orbits to the station-keeping box: {num(card.orbits_to_box)}']
    if card.optimal_orbits is not None:
        lines.append(f'time-optimal bound: {card.optimal_orbits:.4g} orbits; ratio '
                     f'{num(card.ratio_to_optimal, ".3g", "none (never in the box)")}')
    return lines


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
    'report': (report, 'a controller\'s report card: answers, round trip, fail-safe, '
                       'saturation, orbits to 1 deg and to the box'),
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
        if name == 'report':
            p.add_argument('--optimal', type=finite_float, default=None,
                           metavar='BOUND_ORBITS',
                           help='the time-optimal bound of the case [orbits] (tether-hil '
                                'optimal): report the ratio to it')
        p.set_defaults(bag_main=func)


def main(args: argparse.Namespace) -> int:
    return args.bag_main(args)
