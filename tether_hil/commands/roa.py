"""``tether-hil roa``: region of attraction of each law, by vectorised Monte Carlo."""
from __future__ import annotations

import argparse
from pathlib import Path

from tether_hil.commands.common import (add_engine_options, add_params_options, add_tuned_option,
                                        check_output_file, config_label, engine_settings,
                                        finite_float, positive_int, print_json, say)

HELP = 'region of attraction of each law by vectorised Monte Carlo over initial offsets'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    add_tuned_option(parser)
    parser.add_argument('--samples', type=positive_int, required=True,
                        help='initial offsets (each law runs all of them)')
    parser.add_argument('--orbits', type=finite_float, default=10.0,
                        help='horizon of each run [orbits] (default 10)')
    parser.add_argument('--max-phi-deg', type=finite_float, default=60.0,
                        help='largest initial out-of-plane amplitude sampled [deg] '
                             '(default 60)')
    parser.add_argument('--seed', type=int, default=1, help='random seed (default 1)')
    add_engine_options(parser)
    parser.add_argument('-o', '--output', type=Path, required=True, help='PNG file to write')


def main(args: argparse.Namespace) -> int:
    from tether_controller.law import derive
    from tether_controller.params import load_controller_config
    from tether_hil.analysis.compare import comparison_configs
    from tether_hil.analysis.roa import RoaSettings, estimate
    from tether_hil.analysis.tune import tuned_or_tune
    from tether_hil.offline.engine import Engine
    from tether_hil.offline.loop import steps_for_orbits
    from tether_hil.present.figures import plot_roa
    from tether_hil.present.progress import progress_line
    from tether_sim.params import load_plant_config

    settings = RoaSettings(samples=args.samples, orbits=args.orbits, seed=args.seed,
                           max_phi_deg=args.max_phi_deg)
    plant_config = load_plant_config(args.params_file)
    steps_for_orbits(plant_config, args.orbits)  # refuse a bad horizon before any work
    check_output_file(args.output, '-o')
    base = load_controller_config(args.params_file)
    report = say('roa')
    tuned = None if args.tuned is None else tuned_or_tune(args.params_file, args.tuned)
    configs = comparison_configs(base, tuned)
    for config in configs.values():
        derive(config)  # refuse a law that cannot work before any work
    with Engine(engine_settings(args), report) as engine:
        report(f'{len(configs)} laws x {args.samples} samples, {args.orbits:g} orbits, '
               f'{engine.workers} process(es) ({engine.where})')
        result = estimate(plant_config, configs, settings, engine,
                          progress_line('roa: tasks', 'tasks'))
    a1 = derive(base).a1
    plot_roa(result, plant_config, a1, args.output,
             f'{config_label(args.params_file)}: converged within {args.orbits:g} orbits, '
             f'commands from the laws {", ".join(configs)}')
    summary = result.summary(a1)
    if args.json:
        print_json(summary | {'figure': str(args.output)})
        return 0
    print(f'{"law":<16} {"converged":>9} {"not conv.":>9} {"failed":>7} {"radius":>8}')
    for name, row in summary['laws'].items():
        print(f'{name:<16} {100 * row["converged"]:>8.1f}% '
              f'{100 * row["not converged"]:>8.1f}% {100 * row["failed"]:>6.1f}% '
              f'{row["radius_deg"]:>6.1f}°')
    print(f'{summary["trajectories"]} trajectories x {summary["steps"]} steps in '
          f'{summary["wall_s"]:.1f} s on {summary["jobs"]} process(es) '
          f'({summary["trajectory_steps_per_s"]:.3g} trajectory-steps/s); wrote {args.output}')
    return 0
