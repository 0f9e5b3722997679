"""``tether-hil optimal``: the time-optimal (or minimum-energy) tension profile, the bound
every law is measured against (:mod:`tether_hil.analysis.optimal`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from tether_hil.commands.common import (EXIT_FAILURE, add_params_options, bounded_int,
                                        check_bag_target, config_label, finite_float, print_result,
                                        say, warn)

HELP = ('time-optimal (or minimum-energy) tension profile by CasADi + IPOPT on the plant\'s '
        'model and hold, re-simulated by the plant')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    parser.add_argument('--target-deg', type=finite_float, default=1.0,
                        help='out-of-plane amplitude A to reach [deg] (default 1)')
    parser.add_argument('--no-terminal-in-plane', action='store_true',
                        help='drop the in-plane terminal condition (|theta~| <= 1 deg, '
                             '|omega_theta| <= 0.02 Omega, |l - l*| <= 0.02 l*, '
                             '|v| <= 0.02 l* Omega)')
    parser.add_argument('--hold-orbits', type=finite_float, default=None, metavar='ORBITS',
                        help='after the first reach, hold the terminal condition this long '
                             '(the tail optimised too, inside the path constraints; the bound '
                             'stays the first reach) [orbits] (default 0.5 with '
                             '--no-terminal-in-plane, else 0)')
    parser.add_argument('--theta-max-deg', type=finite_float, default=30.0,
                        help='path constraint |theta~| [deg] (default 30)')
    parser.add_argument('--length-range', type=finite_float, nargs=2, default=(0.5, 1.5),
                        metavar=('LOW', 'HIGH'), help='path constraint on l [l*] '
                                                      '(default 0.5 1.5)')
    parser.add_argument('--tension-min', type=finite_float, default=None,
                        help='smallest -T [N] (default: the params file\'s)')
    parser.add_argument('--tension-max', type=finite_float, default=None,
                        help='largest -T [N] (default: the params file\'s)')
    parser.add_argument('--objective', choices=('time', 'energy'), default='time',
                        help='time: fewest control periods; energy: least sum (T - T_nom)^2 '
                             'dt at a horizon (default time)')
    parser.add_argument('--horizon', type=finite_float, default=None, metavar='ORBITS',
                        help='energy: the horizon [orbits] (default 1.5 x the time-optimal)')
    parser.add_argument('--guesses', type=bounded_int(1, 100), default=10,
                        help='initial guesses at the optimum\'s horizon (default 10)')
    parser.add_argument('--seed', type=bounded_int(0), default=0,
                        help='seed of the random guesses (default 0)')
    parser.add_argument('--max-orbits', type=finite_float, default=5.0,
                        help='give up beyond this horizon [orbits] (default 5)')
    parser.add_argument('--bag', type=Path, default=None,
                        help='write the re-simulated optimal run as a bag here')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing bag folder')


def run_parameters(args: argparse.Namespace) -> dict[str, dict]:
    """Each node's parameters (the band overridden by --tension-min/--tension-max)."""
    from tether_hil.present.trajectory_bag import recorded_parameters

    out = recorded_parameters(args.params_file)
    for name in ('tension_min', 'tension_max'):
        value = getattr(args, name)
        if value is not None:
            out = {node: dict(values, **{name: value}) for node, values in out.items()}
    return out


def main(args: argparse.Namespace) -> int:
    from tether_controller.law import derive
    from tether_controller.params import ControllerConfig
    from tether_hil.analysis.optimal import OptimalSettings, time_optimal
    from tether_rig.names import CONTROLLER_NODE, PLANT_NODE
    from tether_sim.params import PlantConfig

    parameters = run_parameters(args)
    plant = PlantConfig.from_values(parameters[PLANT_NODE])
    settings = OptimalSettings(
        target_deg=args.target_deg, terminal_in_plane=not args.no_terminal_in_plane,
        theta_max_deg=args.theta_max_deg, length_min=args.length_range[0],
        length_max=args.length_range[1], objective=args.objective, guesses=args.guesses,
        seed=args.seed, horizon_orbits=args.horizon, max_orbits=args.max_orbits,
        hold_orbits=args.hold_orbits)
    law = None
    if args.bag is not None:
        law = derive(ControllerConfig.from_values(parameters[CONTROLLER_NODE]))
        check_bag_target(args.bag, args.overwrite)  # before the solves, not after them
    result = time_optimal(plant, settings, say('optimal'))
    summary = result.summary()
    if args.bag is not None:
        from tether_hil.analysis.optimal import profile_record
        from tether_hil.bag import PROFILE_RECORD, law_metadata
        from tether_hil.present.trajectory_bag import write_trajectory

        summary['bag'] = str(write_trajectory(
            args.bag, result.trajectory, law, parameters, overwrite=args.overwrite,
            records={PROFILE_RECORD: law_metadata(profile_record(result))}).parent)
    if not args.json:
        summary = {k: v for k, v in summary.items() if k not in ('search', 'spread')}
    print_result(summary, args.json, f'{settings.objective}-optimal profile for '
                                     f'{config_label(args.params_file)}')
    if not result.claim_met:
        warn([f'the re-simulation misses the optimiser\'s claim: {result.claim_detail}'])
        return EXIT_FAILURE
    return 0
