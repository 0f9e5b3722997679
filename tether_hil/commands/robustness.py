"""``tether-hil robustness``: the law under each injected fault, as a Markdown table."""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from tether_hil.commands.common import (add_engine_options, add_optimal_option,
                                        add_params_options, check_output_file, config_label,
                                        engine_settings, finite_float, json_text, print_json,
                                        say)

HELP = 'the law under each injected fault: a Markdown table (--json: the rows)'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    parser.add_argument('--orbits', type=finite_float, required=True, help='orbits per case')
    parser.add_argument('--target-deg', type=finite_float, default=2.0,
                        help='amplitude [deg] whose first crossing is reported (default 2)')
    parser.add_argument('-o', '--output', type=Path, default=None,
                        help='file to write, Markdown (or JSON with --json) (default: stdout)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing output file')
    parser.add_argument('--source', default=None,
                        help='how to name the params file in the table (default: its name, e.g. '
                             'config/default.yaml)')
    parser.add_argument('--model-error', action='store_true',
                        help='add rows with m, l*, mu and r0 each 10 %% off in the plant only '
                             '(the law designed on the params file\'s values)')
    add_optimal_option(parser)
    add_engine_options(parser)


def main(args: argparse.Namespace) -> int:
    from tether_controller.law import derive
    from tether_controller.params import load_controller_config
    from tether_hil.analysis.bound import bound_orbits
    from tether_hil.analysis.robustness import (SEED, box_ratio, check_target, markdown,
                                                robustness)
    from tether_hil.offline.engine import Engine
    from tether_hil.offline.loop import steps_for_orbits
    from tether_hil.present.progress import progress_line
    from tether_sim.params import load_plant_config

    plant_config = load_plant_config(args.params_file)
    law = derive(load_controller_config(args.params_file))
    steps_for_orbits(plant_config, args.orbits)  # refuse a bad horizon before any work
    check_target(args.target_deg)
    bound = None if args.optimal is None else bound_orbits(args.optimal)
    if args.output is not None:
        check_output_file(args.output, '-o', overwrite=args.overwrite)
    report = say('robustness')
    with Engine(engine_settings(args), report) as engine:
        rows = robustness(plant_config, law, args.orbits, args.target_deg, engine,
                          progress_line('robustness: fault cases', 'cases'), args.model_error)
    source = args.source or config_label(args.params_file)
    if args.json:
        result = {'params_file': source, 'orbits': args.orbits, 'target_deg': args.target_deg,
                  'fault_seed': SEED, 'optimal_orbits': bound,
                  'rows': [dataclasses.asdict(r) | {'ratio_to_optimal': box_ratio(r, bound)}
                           for r in rows]}
        if args.output is None:
            print_json(result)
            return 0
        text = json_text(result) + '\n'
    else:
        text = markdown(rows, args.orbits, args.target_deg, source, bound, args.model_error)
        if args.output is None:
            print(text, end='')
            return 0
    partial = args.output.with_name(args.output.name + '.partial')
    partial.write_text(text)
    partial.replace(args.output)  # the whole table or nothing
    print(f'wrote {args.output}', file=sys.stderr)
    return 0
