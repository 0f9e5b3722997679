"""``tether-hil simulate``: the closed loop offline (the nodes' code), summarised."""
from __future__ import annotations

import argparse
from pathlib import Path

from tether_hil.commands.common import (RUN_ORBITS, add_optimal_option, add_params_options,
                                        check_bag_target, config_label, finite_float,
                                        print_result, warn)
from tether_rig.errors import ConfigError

HELP = 'run the closed loop offline and summarise it'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    parser.add_argument('--orbits', type=finite_float, default=RUN_ORBITS,
                        help=f'orbits to simulate (default {RUN_ORBITS:g}, as run)')
    parser.add_argument('--bag', type=Path, default=None, help='also write the run as a bag here')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing bag folder')
    add_optimal_option(parser)
    parser.add_argument('--view', action='store_true',
                        help='with --bag: also write the view (tether/markers, '
                             'tether/view_signals) for Foxglove, as the view node would')


def view_config(params_file: Path):
    """The view node's settings from its ``tether_view`` section (and the shared one)."""
    from tether_hil.rig.node_params import NODE_SPECS
    from tether_hil.present.view import ViewConfig
    from tether_rig.names import VIEW_NODE
    from tether_rig.params import node_values, read_params_file

    return ViewConfig.from_values(node_values(read_params_file(params_file), VIEW_NODE,
                                              NODE_SPECS[VIEW_NODE]))


def main(args: argparse.Namespace) -> int:
    from tether_controller.law import derive
    from tether_controller.law.mpc import MpcPlanner
    from tether_controller.params import load_controller_config
    from tether_hil.analysis.bound import bound_orbits, ratio_keys
    from tether_hil.offline.loop import domain_warnings, simulate, steps_for_orbits
    from tether_hil.offline.metrics import summarize
    from tether_hil.present.progress import progress_line
    from tether_sim.model import model_error_text
    from tether_sim.params import load_plant_config

    if args.view and args.bag is None:
        raise ConfigError('--view: writes the view into the bag, so it needs --bag DIR')
    view = view_config(args.params_file) if args.view else None
    bound = None if args.optimal is None else bound_orbits(args.optimal)
    plant_config = load_plant_config(args.params_file)
    law = derive(load_controller_config(args.params_file))
    steps = steps_for_orbits(plant_config, args.orbits)
    if args.bag is not None:
        check_bag_target(args.bag, args.overwrite)  # before the simulation, not after it
    warn(domain_warnings(plant_config, law))
    planner = MpcPlanner(law) if law.config.law == 'mpc' else None
    traj = simulate(plant_config, law, steps, progress_line('simulate'),
                    None if planner is None else planner.command)
    summary = summarize(traj, law) | ({} if planner is None else planner.summary())
    summary |= ratio_keys(summary, bound)
    if args.bag is not None:
        from tether_hil.present.trajectory_bag import recorded_parameters, write_trajectory

        summary['bag'] = str(write_trajectory(args.bag, traj, law, recorded_parameters(
            args.params_file), overwrite=args.overwrite, view=view).parent)
    title = f'closed loop from {config_label(args.params_file)}'
    if summary['model_error']:
        title += (' (model error: the plant\'s truth has '
                  f'{model_error_text(summary["model_error"])} of the controller\'s model)')
    print_result(summary, args.json, title)
    return 0
