"""``tether-hil``: offline tools that share the nodes' code paths.

Errors a user can act on (bad files, refused laws) print one line ``tether-hil: error: ...``
and exit with status 2; a solver or plant failure exits with status 3.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

from tether_controller.law import TensionLaw, derive
from tether_controller.params import load_controller_config
from tether_sim.model import STATE_NAMES
from tether_sim.params import load_plant_config

EXIT_USAGE = 2
EXIT_FAILURE = 3


def default_params_file() -> Path:
    """config/default.yaml from the installed share directory, else from the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('tether_hil')) / 'config' / 'default.yaml'
    except (ImportError, LookupError, KeyError, ValueError):
        return Path(__file__).resolve().parent.parent / 'config' / 'default.yaml'


def load_law(params_file: Path) -> TensionLaw:
    return derive(load_controller_config(params_file))


def print_result(result: dict, as_json: bool, title: str) -> None:
    if as_json:
        print(json.dumps(result, indent=2, sort_keys=True))
        return
    print(title)
    width = max(len(k) for k in result)
    for key, value in result.items():
        if isinstance(value, float):
            value = f'{value:.6g}'
        elif isinstance(value, (list, dict)):
            value = json.dumps(value)
        print(f'  {key:<{width}}  {value}')


def cmd_law(args: argparse.Namespace) -> int:
    law = load_law(args.params_file)
    result = law.summary()
    if args.state is not None:
        tension, clamped = law.command(args.state)
        result['state'] = dict(zip(STATE_NAMES, args.state))
        result['tension_N'] = tension
        result['tension_clamped'] = clamped
    print_result(result, args.json, f'law derived from {args.params_file}')
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from tether_hil.simulate import simulate, steps_for_orbits, summarize, terminal_progress

    plant_config = load_plant_config(args.params_file)
    law = load_law(args.params_file)
    steps = steps_for_orbits(plant_config, args.orbits)
    traj = simulate(plant_config, law, steps, terminal_progress('simulate'))
    summary = summarize(traj, law)
    print_result(summary, args.json, f'closed loop from {args.params_file}')
    return 0


def finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r} is not a finite number')
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='tether-hil', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)

    def with_params(p: argparse.ArgumentParser) -> None:
        p.add_argument('--params-file', type=Path, default=None,
                       help='ROS 2 params file (default: the package\'s config/default.yaml)')
        p.add_argument('--json', action='store_true', help='machine-readable output')

    p = sub.add_parser('law', help='derive the tension law and print it')
    with_params(p)
    p.add_argument('--state', type=finite_float, nargs=len(STATE_NAMES), default=None,
                   metavar=tuple(STATE_NAMES),
                   help='full state (absolute theta and l, SI units): print the tension T [N]'
                        ' the controller would command (key tension_N)')
    p.set_defaults(func=cmd_law)

    p = sub.add_parser('simulate', help='run the closed loop offline and summarise it')
    with_params(p)
    p.add_argument('--orbits', type=finite_float, required=True, help='orbits to simulate')
    p.set_defaults(func=cmd_simulate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, 'params_file', 'absent') is None:
        args.params_file = default_params_file()
    try:
        return args.func(args)
    except ValueError as err:
        print(f'tether-hil: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    except RuntimeError as err:
        print(f'tether-hil: failed: {err}', file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print('tether-hil: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
