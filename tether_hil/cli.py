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
from tether_sim.params import CONTROLLER_NODE, MODES, PLANT_NODE, load_plant_config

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


def warn(lines: Sequence[str]) -> None:
    for line in lines:
        print(f'tether-hil: warning: {line}', file=sys.stderr)


def cmd_simulate(args: argparse.Namespace) -> int:
    from tether_hil.simulate import (domain_warnings, simulate, steps_for_orbits, summarize,
                                     terminal_progress)

    plant_config = load_plant_config(args.params_file)
    law = load_law(args.params_file)
    warn(domain_warnings(plant_config, law))
    if args.bag is not None:
        from tether_hil.bag import check_target

        check_target(args.bag, args.overwrite)  # before the simulation, not after it
    steps = steps_for_orbits(plant_config, args.orbits)
    traj = simulate(plant_config, law, steps, terminal_progress('simulate'))
    summary = summarize(traj, law)
    if args.bag is not None:
        from tether_hil.simbag import write_trajectory

        summary['bag'] = str(write_trajectory(args.bag, traj, law, run_parameters(
            args.params_file), overwrite=args.overwrite).parent)
    print_result(summary, args.json, f'closed loop from {args.params_file}')
    return 0


def run_parameters(params_file: Path) -> dict[str, dict]:
    """Each node's resolved parameters, as a bag records them."""
    from tether_controller.params import controller_values
    from tether_sim.params import plant_values

    return {PLANT_NODE: plant_values(params_file),
            CONTROLLER_NODE: controller_values(params_file)}


def cmd_run(args: argparse.Namespace) -> int:
    import dataclasses

    from tether_hil import run
    from tether_hil.simulate import domain_warnings, steps_for_orbits

    plant_config = load_plant_config(args.params_file)
    overrides = {k: v for k, v in (('mode', args.mode), ('time_scale', args.time_scale))
                 if v is not None}
    plant_config = dataclasses.replace(plant_config, **overrides)  # validates them
    # refuse a law that cannot work before anything starts
    warn(domain_warnings(plant_config, load_law(args.params_file)))
    steps = steps_for_orbits(plant_config, args.orbits)
    bag_dir = args.bag if args.bag is not None else run.default_bag_dir()
    if bag_dir.exists() and any(bag_dir.iterdir()) and not args.overwrite:
        raise ValueError(f'bag folder {bag_dir} exists and is not empty; pass --overwrite '
                         'to replace it')
    if plant_config.mode == 'lockstep':
        expected = steps / run.MIN_LOCKSTEP_RATE
    else:
        expected = steps * plant_config.control_period / plant_config.time_scale
    print(f'run: {steps} steps ({args.orbits:g} orbits) in {plant_config.mode} mode, '
          f'bag {bag_dir}', file=sys.stderr)
    outcome = run.execute(args.params_file, bag_dir, steps, expected,
                          log_dir=bag_dir.with_name(bag_dir.name + '.logs'),
                          mode=args.mode, time_scale=args.time_scale,
                          overwrite=args.overwrite)
    print(f'run: {outcome.reason.splitlines()[0]} after {outcome.wall_s:.1f} s; exit '
          'codes ' + ', '.join(f'{k} {v}' for k, v in outcome.exit_codes.items()),
          file=sys.stderr)
    if not outcome.ok:
        print(outcome.reason, file=sys.stderr)
    if not (bag_dir / 'metadata.yaml').exists():
        raise RuntimeError(f'the run left no bag in {bag_dir}; node logs in '
                           f'{bag_dir.name}.logs')
    report = run.report(bag_dir, outcome)
    lines = [f.line() for f in report['checks']]
    result = report['summary'] | report['loop'] | {'bag': str(bag_dir)}
    print_result(result | {'checks': lines} if args.json else result, args.json,
                 f'HIL run, bag {bag_dir}')
    if not args.json:
        print('\n'.join(lines))
    passed = all(f.ok for f in report['checks'])
    return 0 if outcome.ok and passed else (EXIT_FAILURE if not outcome.ok else 1)


def cmd_bag_info(args: argparse.Namespace) -> int:
    from tether_hil.bag import info

    print_result(info(args.directory), args.json, f'bag {args.directory}')
    return 0


def cmd_bag_check(args: argparse.Namespace) -> int:
    from tether_hil.replay import check_run, load_run

    run = load_run(args.directory)
    findings = check_run(run)
    for finding in findings:
        print(finding.line())
    failed = [f for f in findings if not f.ok]
    print(f'{len(findings) - len(failed)} passed, {len(failed)} failed')
    return 1 if failed else 0


def cmd_bag_recover(args: argparse.Namespace) -> int:
    import dataclasses

    from tether_hil.bag import recover

    report = recover(args.directory)
    print_result(dataclasses.asdict(report), args.json, f'recovered {args.directory}')
    return 0


def cmd_bag_plot(args: argparse.Namespace) -> int:
    from tether_hil.plot import plot_bag

    plot_bag(args.directory, args.output)
    print(f'wrote {args.output}')
    return 0


def cmd_robustness(args: argparse.Namespace) -> int:
    from tether_hil.robustness import markdown, robustness

    plant_config = load_plant_config(args.params_file)
    law = load_law(args.params_file)
    if args.output is not None and args.output.exists() and not args.overwrite:
        raise ValueError(f'{args.output} exists; pass --overwrite to replace it')
    rows = robustness(plant_config, law, args.orbits, args.target_deg,
                      lambda name: print(f'robustness: {name}', file=sys.stderr))
    text = markdown(rows, args.orbits, args.target_deg, args.source or str(args.params_file))
    if args.output is None:
        print(text, end='')
    else:
        partial = args.output.with_name(args.output.name + '.partial')
        partial.write_text(text)
        partial.replace(args.output)  # the whole table or nothing
        print(f'wrote {args.output}', file=sys.stderr)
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
    p.add_argument('--bag', type=Path, default=None, help='also write the run as a bag here')
    p.add_argument('--overwrite', action='store_true', help='replace an existing bag folder')
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser('run', help='the HIL run: plant, controller and recorder as processes')
    with_params(p)
    p.add_argument('--orbits', type=finite_float, required=True, help='orbits to run')
    p.add_argument('--mode', choices=MODES, default=None,
                   help='override the plant\'s mode (default: the params file\'s)')
    p.add_argument('--time-scale', type=finite_float, default=None,
                   help='realtime mode: simulated seconds per wall-clock second')
    p.add_argument('--bag', type=Path, default=None,
                   help='bag folder (default: bags/runs/run_<UTC time>)')
    p.add_argument('--overwrite', action='store_true', help='replace an existing bag folder')
    p.set_defaults(func=cmd_run)

    p = sub.add_parser('robustness', help='the law under each injected fault: a Markdown table')
    with_params(p)
    p.add_argument('--orbits', type=finite_float, required=True, help='orbits per case')
    p.add_argument('--target-deg', type=finite_float, default=2.0,
                   help='amplitude [deg] whose first crossing is reported (default 2)')
    p.add_argument('-o', '--output', type=Path, default=None,
                   help='Markdown file to write (default: stdout)')
    p.add_argument('--overwrite', action='store_true', help='replace an existing output file')
    p.add_argument('--source', default=None,
                   help='how to name the params file in the table (default: its path)')
    p.set_defaults(func=cmd_robustness)

    bag = sub.add_parser('bag', help='inspect, check, recover and plot bags')
    bag_sub = bag.add_subparsers(dest='bag_command', required=True)
    for name, func, text in (('info', cmd_bag_info, 'topics, counts, parameters, law'),
                             ('check', cmd_bag_check, 'replay checks; exit 0 only if all hold'),
                             ('recover', cmd_bag_recover, 'make a killed recording readable')):
        p = bag_sub.add_parser(name, help=text)
        p.add_argument('directory', type=Path)
        p.add_argument('--json', action='store_true', help='machine-readable output')
        p.set_defaults(func=func)
    p = bag_sub.add_parser('plot', help='amplitude, theta, length and tension over orbits')
    p.add_argument('directory', type=Path)
    p.add_argument('-o', '--output', type=Path, required=True, help='PNG file to write')
    p.set_defaults(func=cmd_bag_plot)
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
