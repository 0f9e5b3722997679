"""``tether-hil``: offline tools that share the nodes' code paths.

Errors a user can act on (bad files, refused laws) print one line ``tether-hil: error: ...``
and exit with status 2; a solver or plant failure exits with status 3.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Sequence

from tether_controller.law import TensionLaw, derive
from tether_controller.params import load_controller_config
from tether_sim.model import STATE_NAMES
from tether_sim.params import CONTROLLER_NODE, MODES, PLANT_NODE, load_plant_config

EXIT_USAGE = 2
EXIT_FAILURE = 3
RUN_ORBITS = 10.0  # default of run: ~15 s in lockstep, phi from 10 deg to about 3 deg


def default_params_file() -> Path:
    """config/default.yaml from the installed share directory, else from the source tree."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory('tether_hil')) / 'config' / 'default.yaml'
    except (PackageNotFoundError, OSError):  # not installed, or no ament index at all
        source = Path(__file__).resolve().parents[1] / 'config' / 'default.yaml'
        if not source.is_file():
            raise ValueError('tether_hil is not in the ament index (AMENT_PREFIX_PATH) and '
                             f'{source} does not exist: pass --params-file') from None
        return source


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
    from tether_hil.bag import check_target
    from tether_hil.simulate import domain_warnings, steps_for_orbits

    plant_config = load_plant_config(args.params_file)
    overrides = {k: v for k, v in (('mode', args.mode), ('time_scale', args.time_scale))
                 if v is not None}
    plant_config = dataclasses.replace(plant_config, **overrides)  # validates them
    # refuse a law that cannot work before anything starts
    warn(domain_warnings(plant_config, load_law(args.params_file)))
    steps = steps_for_orbits(plant_config, args.orbits)
    bag_dir = args.bag if args.bag is not None else run.default_bag_dir()
    check_target(bag_dir, args.overwrite)  # as the recorder will, before anything starts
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
    try:
        report = run.report(bag_dir, outcome)
    except ValueError as err:  # a bag the failed run could not finalise: the run's failure
        if outcome.ok:
            raise
        raise RuntimeError(f'{outcome.reason.splitlines()[0]}; the bag is not readable '
                           f'({err})') from None
    lines = [f.line() for f in report['checks']]
    result = report['summary'] | report['loop'] | {'bag': str(bag_dir)}
    print_result(result | {'checks': lines} if args.json else result, args.json,
                 f'HIL run, bag {bag_dir}')
    if not args.json:
        print('\n'.join(lines))
    if not args.no_plot:
        from tether_hil.plot import plot_bag

        png = plot_bag(bag_dir, args.plot or bag_dir.with_name(bag_dir.name + '.png'),
                       recorded=report['recorded'])
        print(f'plot: {png}', file=sys.stderr if args.json else sys.stdout)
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


def progress_for(command: str):
    """A per-label progress callback factory for long batch and scalar runs (stderr)."""
    from tether_hil.simulate import terminal_progress

    return lambda label: terminal_progress(f'{command}: {label}')


def say(command: str):
    """A report-line printer for long work: progress goes to stderr, results to stdout."""
    return lambda line: print(f'{command}: {line}', file=sys.stderr, flush=True)


def cmd_tune(args: argparse.Namespace) -> int:
    from tether_hil.tune import TuneSettings, tune, tuned_values, write_params

    settings = TuneSettings(max_offset_deg=args.max_offset_deg)
    plant_config = load_plant_config(args.params_file)
    start = load_controller_config(args.params_file)
    derive(start)  # refuse a law that cannot work before the search starts
    result = tune(plant_config, centre_manifold_of(start), settings, say('tune'),
                  progress_for('tune'))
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
        'tether_controller': tuned_values(result.best),
    }
    if args.output is not None:
        command = ' '.join(['tether-hil tune', f'--params-file {args.params_file}',
                            f'--max-offset-deg {args.max_offset_deg:g}', f'-o {args.output}'])
        write_params(args.params_file, result, args.output, command)
        summary['output'] = str(args.output)
    print_result(summary, args.json, f'tuned from {args.params_file}: decay '
                 f'{result.best.predicted_decay_per_orbit:.4g} rad^-2/orbit, '
                 f'{result.gain:.3g} x the starting '
                 f'{result.start.predicted_decay_per_orbit:.4g}')
    return 0


def centre_manifold_of(config):
    """The centre-manifold law tune starts from: ``config`` itself, or its variant."""
    return config if config.law == 'centre_manifold' else config.with_law('centre_manifold')


def tuned_config(args: argparse.Namespace, start):
    """The tuned law: from --tuned FILE, else tuned here up to the file's phi offset."""
    from tether_hil.tune import TuneSettings, tune

    if args.tuned is not None:
        tuned = load_controller_config(args.tuned)
        derive(tuned)
        return tuned
    plant_config = load_plant_config(args.params_file)
    offset = math.degrees(math.hypot(plant_config.initial_offset[0],
                                     plant_config.initial_offset[1] / derive(start).a1))
    if not offset > 0.0:
        raise ValueError('the params file starts with no out-of-plane offset to tune for; '
                         'pass --tuned FILE')
    base = centre_manifold_of(start)
    say(args.command)(f'tuning for offsets up to {offset:.3g} deg (pass --tuned FILE to skip)')
    return tune(plant_config, base, TuneSettings(max_offset_deg=offset), say(args.command),
                progress_for(args.command)).best.config


def cmd_compare(args: argparse.Namespace) -> int:
    from tether_hil.compare import comparison_configs, compare, plot, table_lines

    plant_config = load_plant_config(args.params_file)
    base = load_controller_config(args.params_file)
    configs = comparison_configs(base, tuned_config(args, base))
    runs = compare(plant_config, configs, args.orbits, progress_for('compare'))
    plot(runs, plant_config, args.output, f'{args.params_file}: {args.orbits:g} orbits')
    if args.json:
        print(json.dumps({'runs': [r.row for r in runs], 'figure': str(args.output)},
                         indent=2, sort_keys=True))
    else:
        print('\n'.join(table_lines(runs)))
        print(f'wrote {args.output}')
    return 0


def cmd_roa(args: argparse.Namespace) -> int:
    from tether_hil.compare import comparison_configs
    from tether_hil.roa import RoaSettings, default_jobs, estimate, plot

    jobs = default_jobs() if args.jobs is None else args.jobs
    settings = RoaSettings(samples=args.samples, orbits=args.orbits, seed=args.seed,
                           max_phi_deg=args.max_phi_deg)
    plant_config = load_plant_config(args.params_file)
    base = load_controller_config(args.params_file)
    tuned = None if args.tuned is None else tuned_config(args, base)
    configs = comparison_configs(base, tuned)
    report = say('roa')
    report(f'{len(configs)} laws x {args.samples} samples, {args.orbits:g} orbits, '
           f'{jobs} process(es)')
    result = estimate(plant_config, configs, settings, jobs=jobs, report=report)
    a1 = derive(base).a1
    plot(result, plant_config, a1, args.output,
         f'{args.params_file}: converged within {args.orbits:g} orbits')
    summary = result.summary(a1)
    if args.json:
        print(json.dumps(summary | {'figure': str(args.output)}, indent=2, sort_keys=True))
        return 0
    print(f'{"law":<16} {"converged":>9} {"not conv.":>9} {"failed":>7} {"radius":>8}')
    for name, row in summary['laws'].items():
        print(f'{name:<16} {100 * row["converged"]:>8.1f}% {100 * row["not converged"]:>8.1f}% '
              f'{100 * row["failed"]:>6.1f}% {row["radius_deg"]:>6.1f}°')
    print(f'{summary["trajectories"]} trajectories x {summary["steps"]} steps in '
          f'{summary["wall_s"]:.1f} s on {summary["jobs"]} process(es) '
          f'({summary["trajectory_steps_per_s"]:.3g} trajectory-steps/s); wrote {args.output}')
    return 0


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f'{text!r} must be an integer >= 1')
    return value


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
    p.add_argument('--orbits', type=finite_float, default=RUN_ORBITS,
                   help=f'orbits to run (default {RUN_ORBITS:g})')
    p.add_argument('--plot', type=Path, default=None, metavar='PNG',
                   help='plot of the run (default: <bag folder>.png)')
    p.add_argument('--no-plot', action='store_true', help='do not plot the run')
    p.add_argument('--mode', choices=MODES, default=None,
                   help='override the plant\'s mode (default: the params file\'s)')
    p.add_argument('--time-scale', type=finite_float, default=None,
                   help='realtime mode: simulated seconds per wall-clock second')
    p.add_argument('--bag', type=Path, default=None,
                   help='bag folder (default: bags/runs/run_<UTC time>)')
    p.add_argument('--overwrite', action='store_true', help='replace an existing bag folder')
    p.set_defaults(func=cmd_run)

    p = sub.add_parser('tune', help='search the centre-manifold law for the fastest decay '
                       'that keeps its tension band and its predicted decay')
    with_params(p)
    p.add_argument('--max-offset-deg', type=finite_float, required=True,
                   help='largest initial out-of-plane offset the tuned law must handle [deg]')
    p.add_argument('-o', '--output', type=Path, default=None,
                   help='write the tuned params file here (the nodes accept it)')
    p.set_defaults(func=cmd_tune)

    def with_tuned(p: argparse.ArgumentParser) -> None:
        p.add_argument('--tuned', type=Path, default=None,
                       help='params file of the tuned law (from tether-hil tune)')

    p = sub.add_parser('compare', help='one initial condition under linear, rupp, '
                       'centre_manifold, tuned and scheduled: table and figure')
    with_params(p)
    with_tuned(p)
    p.add_argument('--orbits', type=finite_float, required=True, help='orbits to simulate')
    p.add_argument('-o', '--output', type=Path, required=True, help='PNG file to write')
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser('roa', help='region of attraction of each law by vectorised Monte '
                       'Carlo over initial offsets')
    with_params(p)
    with_tuned(p)
    p.add_argument('--samples', type=positive_int, required=True,
                   help='initial offsets (each law runs all of them)')
    p.add_argument('--orbits', type=finite_float, default=10.0,
                   help='horizon of each run [orbits] (default 10)')
    p.add_argument('--max-phi-deg', type=finite_float, default=60.0,
                   help='largest initial out-of-plane amplitude sampled [deg] (default 60)')
    p.add_argument('--seed', type=int, default=1, help='random seed (default 1)')
    p.add_argument('--jobs', type=positive_int, default=None,
                   help='worker processes (default: up to 2, the cores available)')
    p.add_argument('-o', '--output', type=Path, required=True, help='PNG file to write')
    p.set_defaults(func=cmd_roa)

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


def use_own_ament_index() -> None:
    """Point ament_index_python at this Python's prefix when nothing else does.

    ROS message definitions (for bags) and the default config are looked up in the ament
    index, which needs AMENT_PREFIX_PATH; a sourced workspace or ``./dev`` sets it. Run
    straight from a venv (``.venv/bin/tether-hil``) it is unset, and the venv itself is the
    prefix that holds the index (the ROS wheels' and this package's share/ files).
    """
    if not os.environ.get('AMENT_PREFIX_PATH') and \
            (Path(sys.prefix) / 'share' / 'ament_index').is_dir():
        os.environ['AMENT_PREFIX_PATH'] = sys.prefix


def main(argv: Sequence[str] | None = None) -> int:
    use_own_ament_index()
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
