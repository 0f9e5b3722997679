"""``tether-hil tune``: the fastest centre-manifold law that keeps its band and decay."""
from __future__ import annotations

import argparse
from pathlib import Path

from tether_hil.commands.common import (add_engine_options, add_params_options, check_output_file,
                                        config_label, engine_settings, finite_float, print_result,
                                        progress_for, say, warn)

HELP = ('search the centre-manifold law for the fastest decay that keeps its tension band '
        'and its predicted decay')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    parser.add_argument('--max-offset-deg', type=finite_float, required=True,
                        help='largest initial out-of-plane offset the tuned law must handle '
                             '[deg]')
    parser.add_argument('-o', '--output', type=Path, default=None,
                        help='write the tuned params file here (the nodes accept it)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing output file')
    add_engine_options(parser)


def main(args: argparse.Namespace) -> int:
    from tether_controller.law import derive
    from tether_controller.params import load_controller_config
    from tether_hil.analysis.tune import (D_GRID, TuneSettings, centre_manifold_of, tune,
                                          tuned_values, write_params)
    from tether_hil.offline.engine import Engine
    from tether_sim.params import load_plant_config

    settings = TuneSettings(max_offset_deg=args.max_offset_deg)
    plant_config = load_plant_config(args.params_file)
    start = load_controller_config(args.params_file)
    derive(start)  # refuse a law that cannot work before the search starts
    if args.output is not None:
        check_output_file(args.output, '-o', overwrite=args.overwrite)
    report = say('tune')
    with Engine(engine_settings(args), report) as engine:
        result = tune(plant_config, centre_manifold_of(start), settings, report,
                      progress_for('tune', 'tasks'), engine)
    summary = {
        'start_predicted_decay_per_orbit': result.start.predicted_decay_per_orbit,
        'start_meets_constraints': result.start_verdict.feasible,
        'start_verdict': result.start_verdict.reason,
        'tuned_predicted_decay_per_orbit': result.best.predicted_decay_per_orbit,
        'gain': result.gain,
        'tuned_tension_range_N': list(result.best_verdict.tension_range_N),
        'tuned_fitted_over_predicted': list(result.best_verdict.fitted_over_predicted),
        'candidates': result.candidates,
        'rounds': result.rounds,
        'at_search_ceiling': result.at_ceiling,
        'tether_controller': tuned_values(result.best),
    }
    label = config_label(args.params_file)
    if args.output is not None:
        command = ' '.join(['tether-hil tune', f'--params-file {label}',
                            f'--max-offset-deg {args.max_offset_deg:g}', f'-o {args.output}'])
        write_params(args.params_file, result, args.output, command, label)
        summary['output'] = str(args.output)
    if result.at_ceiling:
        again = (f'tether-hil tune --params-file {args.output} --max-offset-deg '
                 f'{args.max_offset_deg:g} -o NEW.yaml' if args.output is not None else
                 'write it with -o FILE, then tune again with --params-file FILE')
        warn([f'the tuned decay is the top of the searched range ({D_GRID[-1]:g} x the '
              f'starting decay): a faster law may keep the constraints too; to search '
              f'beyond it: {again}'])
    print_result(summary, args.json, f'tuned from {label}: decay '
                 f'{result.best.predicted_decay_per_orbit:.4g} rad^-2/orbit, '
                 f'{result.gain:.3g} x the starting '
                 f'{result.start.predicted_decay_per_orbit:.4g}')
    return 0
