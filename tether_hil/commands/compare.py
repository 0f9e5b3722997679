"""``tether-hil compare``: one initial condition under every law, table and figure."""
from __future__ import annotations

import argparse
from pathlib import Path

from tether_hil.commands.common import (add_params_options, add_tuned_option, bounded_int,
                                        check_output_file, config_label, finite_float, print_json,
                                        progress_for, say)

HELP = ('one initial condition under linear, rupp, centre_manifold, tuned, scheduled and '
        'pump, against the time-optimal run: table and figure')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    add_tuned_option(parser)
    parser.add_argument('--orbits', type=finite_float, required=True, help='orbits to simulate')
    parser.add_argument('-o', '--output', type=Path, required=True, help='PNG file to write')
    parser.add_argument('--no-optimal', action='store_true',
                        help='skip the time-optimal anchor (its solve takes minutes)')
    parser.add_argument('--optimal-guesses', type=bounded_int(1, 100), default=3,
                        help='initial guesses of the time-optimal solve (default 3; '
                             'tether-hil optimal reports their spread)')


def main(args: argparse.Namespace) -> int:
    from tether_controller.params import load_controller_config
    from tether_hil.analysis.compare import (compare, comparison_configs, optimal_run, table_lines,
                                             with_ratios)
    from tether_hil.analysis.tune import tuned_or_tune
    from tether_hil.offline.loop import steps_for_orbits
    from tether_hil.present.figures import plot_compare
    from tether_sim.params import load_plant_config

    plant_config = load_plant_config(args.params_file)
    steps_for_orbits(plant_config, args.orbits)  # refuse a bad horizon before any work
    check_output_file(args.output, '-o')
    base = load_controller_config(args.params_file)
    report = say('compare')
    if args.tuned is None:
        report('tuning the centre-manifold law for the tuned run (--tuned FILE skips this)')
    configs = comparison_configs(base, tuned_or_tune(args.params_file, args.tuned, report,
                                                     progress_for('compare')))
    report(f'simulating {len(configs)} laws for {args.orbits:g} orbits: {", ".join(configs)}')
    runs = compare(plant_config, configs, args.orbits, progress_for('compare'))
    if not args.no_optimal:
        report(f'the time-optimal anchor: a search over horizons, then '
               f'{args.optimal_guesses} guess(es) (minutes; --no-optimal skips it)')
        anchor = optimal_run(plant_config, args.optimal_guesses, say('compare: optimal'))
        say('compare: optimal')(f'{anchor.row["guesses_converged"]} of '
                                f'{anchor.row["guesses"]} guesses converged; the optimum is '
                                'the best of them')
        runs = [anchor] + runs
    runs = with_ratios(runs)
    plot_compare(runs, plant_config, args.output,
                 f'{config_label(args.params_file)}: {args.orbits:g} orbits, commands from '
                 'each law' + ('' if args.no_optimal else ' and the time-optimal profile'))
    if args.json:
        print_json({'runs': [r.row for r in runs], 'figure': str(args.output)})
    else:
        print('\n'.join(table_lines(runs)))
        print(f'wrote {args.output}')
    return 0
