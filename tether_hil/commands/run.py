"""``tether-hil run``: the HIL run, plant, controller and recorder as processes."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tether_hil.commands.common import (RUN_ORBITS, add_optimal_option, add_params_options,
                                        bounded_int, check_bag_target, check_output_file,
                                        finite_float, print_result, warn)
from tether_hil.rig.recorder_config import check_partial
from tether_rig.errors import ConfigError, RunError
from tether_sim.params import MODES

HELP = 'the HIL run: plant, controller and recorder as processes'
MAX_DOMAIN_ID = 232  # the largest ROS_DOMAIN_ID DDS accepts
STALL_PERIODS = 3.0  # realtime: this many wall-clock control periods without a new state
WAIT_LINE_S = 10.0  # off a terminal: one line per this much waiting for a controller
MPC_STALL_S = 900.0  # lockstep law mpc: its first answer waits for the time-optimal search


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    parser.add_argument('--orbits', type=finite_float, default=RUN_ORBITS,
                        help=f'orbits to run (default {RUN_ORBITS:g})')
    plot = parser.add_mutually_exclusive_group()
    plot.add_argument('--plot', type=Path, default=None, metavar='PNG',
                      help='plot of the run (default: <bag folder>.png)')
    plot.add_argument('--no-plot', action='store_true', help='do not plot the run')
    parser.add_argument('--mode', choices=MODES, default=None,
                        help='override the plant\'s mode (default: the params file\'s)')
    parser.add_argument('--time-scale', type=finite_float, default=None,
                        help='realtime mode: simulated seconds per wall-clock second')
    parser.add_argument('--bag', type=Path, default=None,
                        help='bag folder (default: bags/runs/run_<UTC time>, relative to the '
                             'current folder)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing bag folder (only with a bag that holds a '
                             'state: else the old one is kept)')
    parser.add_argument('--discard-partial', action='store_true',
                        help='with --overwrite: delete the partial bag a killed recorder left '
                             'in .NAME.partial/ beside the bag folder (refused otherwise)')
    parser.add_argument('--freeze-parameters', action='store_true',
                        help='every node refuses run-time parameter changes (ros2 param set) '
                             'for the run; without it each change taken is recorded in the bag')
    parser.add_argument('--recording', choices=('node', 'in-process'), default='node',
                        help='node: the recorder in a process of its own (default); '
                             'in-process: in the plant\'s, which records the bytes it '
                             'publishes (faster on few cores)')
    parser.add_argument('--domain-id', type=bounded_int(0, MAX_DOMAIN_ID), default=None,
                        metavar='N',
                        help='ROS_DOMAIN_ID of the run (default: one reserved for it), e.g. '
                             'to watch it with ros2 topic echo')
    parser.add_argument('--namespace', type=namespace, default='/', metavar='NAME',
                        help='ROS namespace of the rig\'s nodes and topics, its /clock too '
                             '(default: the root), e.g. sat1 for two rigs in one domain')
    parser.add_argument('--controller', choices=('rig', 'external'), default='rig',
                        help='rig: start the rig\'s controller (default); external: start '
                             'the plant and the recorder only and wait for a controller '
                             'brought to the rig (docs/contract.md)')
    parser.add_argument('--pairing-token', type=pairing_token, default=None, metavar='TOKEN',
                        help='the run\'s pairing_token (default: a fresh random one, printed '
                             'with --controller external)')
    parser.add_argument('--pair-timeout', type=finite_float, default=None, metavar='S',
                        help='--controller external: give up when no controller has paired '
                             'after S seconds (default 60)')
    add_optimal_option(parser)
    parser.add_argument('--view', action='store_true',
                        help='also run the view node (tether/markers for Foxglove, recorded; '
                             'its tether_view section of the params file, e.g. foxglove_port)')


def pairing_token(text: str) -> str:
    """A --pairing-token: printable ASCII without spaces, so it survives a params file
    and a command line unchanged."""
    if not text or not text.isascii() or not text.isprintable() or ' ' in text \
            or text[0] in '-0123456789.\'"[{!&*#|>%@`':
        raise argparse.ArgumentTypeError(
            f'{text[:40]!r}: must be printable ASCII without spaces, starting with a letter '
            '(a string in a params file)')
    return text


def namespace(text: str) -> str:
    """A --namespace, as ROS writes it (``sat1`` -> ``/sat1``)."""
    from tether_rig.sections import check_namespace

    try:
        return check_namespace(text, 'namespace')
    except ConfigError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def wait_progress(timeout_s: float, stream=None):
    """The pairing wait on stderr: a line updated in place on a terminal, else a line
    every ``WAIT_LINE_S``."""
    stream = sys.stderr if stream is None else stream
    tty = stream.isatty()
    shown = [-WAIT_LINE_S]

    def show(wall_s: float) -> None:
        if tty:
            stream.write(f'\rrun: waiting for a controller to pair: {wall_s:.0f} of '
                         f'{timeout_s:g} s   ')
        elif wall_s - shown[0] >= WAIT_LINE_S:
            shown[0] = wall_s
            stream.write(f'run: waiting for a controller to pair: {wall_s:.0f} of '
                         f'{timeout_s:g} s\n')
        stream.flush()
    return show


def check_run_config(params_file: Path, overrides: dict, namespace: str = '/') -> tuple:
    """(plant config, law) as the nodes in ``namespace`` will see them: the sections of the
    file that reach each node with the run's overrides on top, every node checked (the
    recorder's too); a section naming a node that does not reach it is refused."""
    from tether_controller.law import derive
    from tether_controller.params import ControllerConfig
    from tether_hil.rig.node_params import NODE_SPECS
    from tether_hil.present.view import ViewConfig
    from tether_hil.rig.recorder_config import RecorderConfig
    from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE, VIEW_NODE
    from tether_rig.params import node_values, read_params_file
    from tether_rig.errors import quote
    from tether_rig.sections import beaten_by, fully_qualified, stray_line, stray_sections
    from tether_sim.params import PlantConfig

    sections = read_params_file(params_file)
    where = f'params file {str(params_file)!r}'
    values = {}
    for node in (PLANT_NODE, CONTROLLER_NODE, RECORDER_NODE, VIEW_NODE):
        fqn = fully_qualified(node, namespace)
        stray = stray_sections(sections, node, fqn)
        if stray:
            raise ConfigError(stray_line(where, stray[0], fqn))
        beaten = beaten_by(sections, fqn, overrides[node])  # (run.write_overrides: fqn)
        if beaten:
            raise ConfigError(
                f'{where}: section {quote(beaten[0])} sets {beaten[1]} after section {fqn}, '
                'into which rcl merges the run\'s own value, so the file would win over the '
                f'run; put section {fqn} after it, or drop {beaten[1]} from it')
        values[node] = node_values(sections, node, NODE_SPECS[node], namespace=namespace,
                                   extra=overrides[node])
    RecorderConfig.from_values(values[RECORDER_NODE])
    ViewConfig.from_values(values[VIEW_NODE])
    plant = PlantConfig.from_values(values[PLANT_NODE])
    return plant, derive(ControllerConfig.from_values(values[CONTROLLER_NODE]))


def kept(bag_dir: Path, outcome, json: bool) -> None:
    """The run did not replace the old bag (no state recorded, or the recorder died): say
    so, never report the old bag as this run's (``--json``: no checks), and fail."""
    reason = (f'{outcome.reason.splitlines()[0].rstrip(":")}; the old bag {bag_dir} is kept: '
              'this run left no finalised bag with a state to replace it')
    if json:
        print_result({'bag': str(bag_dir), 'bag_replaced': False, 'checks': None,
                      'reason': reason}, True, '')
    raise RunError(reason)


def main(args: argparse.Namespace) -> int:
    from tether_hil.analysis.bound import bound_orbits, ratio_keys
    from tether_hil.offline.loop import domain_warnings, steps_for_orbits
    from tether_hil.rig import domain_lock, ros_env, run
    from tether_rig import pairing
    from tether_rig.messages import COMMAND_TOPIC

    external = args.controller == 'external'
    if args.pair_timeout is not None and not external:
        raise ConfigError('--pair-timeout: only --controller external waits for a controller')
    pair_timeout = run.PAIR_TIMEOUT_S if args.pair_timeout is None else args.pair_timeout
    if pair_timeout <= 0.0:
        raise ConfigError(f'--pair-timeout {pair_timeout:g}: must be > 0 s')
    token = args.pairing_token or pairing.new_token()
    bound = None if args.optimal is None else bound_orbits(args.optimal)

    bag_dir = args.bag if args.bag is not None else run.default_bag_dir()
    if args.bag is None:
        try:
            bag_dir.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ConfigError(f'cannot create {bag_dir.parent} for the bag ({err.strerror}); '
                              'pass --bag DIR') from None

    def overrides(steps: int) -> dict:
        return run.node_overrides(bag_dir, steps, args.mode, args.time_scale, args.overwrite,
                                  token, args.recording, args.controller,
                                  args.discard_partial, args.freeze_parameters)

    # the step count needs the physics, which no override changes
    plant_config, law = check_run_config(args.params_file, overrides(1), args.namespace)
    if args.time_scale is not None and plant_config.mode != 'realtime':
        raise ConfigError(f'--time-scale {args.time_scale:g}: only realtime mode has a time '
                          f'scale, and the plant runs {plant_config.mode} (pass --mode realtime)')
    steps = steps_for_orbits(plant_config, args.orbits)
    check_run_config(args.params_file, overrides(steps), args.namespace)
    check_bag_target(bag_dir, args.overwrite)  # as the recorder will, before anything starts
    log_dir = bag_dir.with_name(bag_dir.name + '.logs')
    run.check_log_dir(log_dir)
    if args.overwrite:
        check_partial(bag_dir, args.discard_partial, '--discard-partial')
    old_bag = run.bag_identity(bag_dir) if args.overwrite else None
    if not args.no_plot and args.plot is not None:
        check_output_file(args.plot, '--plot')
    if not external:  # (the rig's law: an external controller brings its own)
        warn(domain_warnings(plant_config, law))  # a law that cannot work is refused above
    domain = ros_env.session_domain_id() if args.domain_id is None else args.domain_id
    domain_lock.hold(domain, args.namespace)  # one run per domain and namespace here
    stall_s = run.STALL_S
    if law.config.law == 'mpc' and not external:  # its first plan: optimal's search
        stall_s = max(stall_s, MPC_STALL_S)
    if plant_config.mode == 'realtime':
        stall_s = max(stall_s, STALL_PERIODS * plant_config.control_period
                      / plant_config.time_scale)
    steps_per_orbit = plant_config.system.orbit_period / plant_config.physics_period
    print(f'run: {steps} steps ({steps / steps_per_orbit:.4g} orbits) in {plant_config.mode} '
          f'mode on ROS_DOMAIN_ID {domain}'
          + (f' in namespace {args.namespace}' if args.namespace != '/' else '')
          + f', bag {bag_dir}', file=sys.stderr)
    pairing_info = {'controller': args.controller}
    if external:
        pairing_info |= {'ros_domain_id': domain, 'namespace': args.namespace,
                         'pairing_token': token, 'command_seal': plant_config.command_seal}
        print(f'run: external controller: ROS_DOMAIN_ID={domain} namespace {args.namespace} '
              f'pairing_token {token} (command_seal {plant_config.command_seal}); waiting up '
              f'to {pair_timeout:g} s for its first command (docs/contract.md)',
              file=sys.stderr)
    progress = run.run_progress(steps, steps_per_orbit)
    try:
        outcome = run.execute(args.params_file, bag_dir, steps, plant_config.physics_period,
                              log_dir=log_dir,
                              mode=args.mode, time_scale=args.time_scale,
                              overwrite=args.overwrite, domain_id=domain, stall_s=stall_s,
                              progress=progress, view=args.view, recording=args.recording,
                              controller=args.controller, pairing_token=token,
                              pair_timeout_s=pair_timeout,
                              pair_progress=wait_progress(pair_timeout) if external else None,
                              discard_partial=args.discard_partial, namespace=args.namespace,
                              freeze_parameters=args.freeze_parameters)
    finally:  # the nodes are stopped (any still running keep their copy of the lock)
        domain_lock.release(domain, args.namespace)
    if sys.stderr.isatty():
        print(file=sys.stderr)  # end the progress line
    if outcome.unpaired:
        raise RunError(f'{outcome.reason} on ROS_DOMAIN_ID {domain}; node logs in '
                       f'{bag_dir.name}.logs')
    print(f'run: {outcome.reason.splitlines()[0].rstrip(":")} after {outcome.wall_s:.1f} s; exit '
          'codes ' + ', '.join(f'{k} {v}' for k, v in outcome.exit_codes.items()),
          file=sys.stderr)
    if not outcome.ok:
        print(outcome.reason, file=sys.stderr)
    warn(outcome.warnings)
    if old_bag is not None and run.bag_identity(bag_dir) == old_bag:
        kept(bag_dir, outcome, args.json)
    if not (bag_dir / 'metadata.yaml').exists():
        raise RunError(f'the run left no bag in {bag_dir}; node logs in '
                       f'{bag_dir.name}.logs')
    try:
        report = run.report(bag_dir, outcome)
    except ValueError as err:  # a bag the failed run could not finalise: the run's failure
        if outcome.ok:
            raise
        raise RunError(f'{outcome.reason.splitlines()[0]}; the bag is not readable '
                       f'({err})') from None
    lines = [f.line() for f in report['checks']]
    result = report['summary'] | ratio_keys(report['summary'], bound) | report['loop'] | {
        'bag': str(bag_dir), 'ros_domain_id': domain, 'namespace': args.namespace}
    result |= pairing_info
    print_result(result | {'checks': lines} if args.json else result, args.json,
                 f'HIL run, bag {bag_dir}')
    if not args.json:
        print('\n'.join(lines))
    if not args.no_plot:
        from tether_hil.present.bag_plot import plot_bag

        png = plot_bag(bag_dir, args.plot or bag_dir.with_name(bag_dir.name + '.png'),
                       recorded=report['recorded'])
        print(f'plot: {png}', file=sys.stderr if args.json else sys.stdout)
    foreign = report['loop']['foreign_commands']
    if foreign:
        print(f'run: failed: {foreign} foreign command(s) on {COMMAND_TOPIC}: a publisher '
              'other than the run\'s controller sent tension commands', file=sys.stderr)
    extra = report['loop']['extra_command_publishers']
    if extra:
        print(f'run: failed: {extra + 1} publishers on {COMMAND_TOPIC} at once (command_seal '
              'off: the plant obeyed them all)', file=sys.stderr)
    return run.exit_status(outcome.ok, all(f.ok for f in report['checks']),
                           foreign + extra + foreign_traffic_failures(report['loop']))


def foreign_traffic_failures(loop: dict) -> int:
    """Print one line per foreign publisher kind on the state topics and /clock (see
    :func:`tether_hil.rig.run.foreign_traffic`); the number of failures."""
    states, clocks = loop['foreign_states'], loop['foreign_clock_publishers']
    if states:
        where = ', '.join(f'{n} on {topic}' for topic, n in
                          sorted(loop['recorded_foreign_states'].items())) or 'none recorded'
        print(f'run: failed: {states} foreign state(s) ({where}): a publisher other than the '
              'plant on the state topics; the controller ignored them', file=sys.stderr)
    if clocks:
        print(f'run: failed: {clocks} publisher(s) besides the plant on its clock topic '
              f'(the plant\'s /diagnostics names them)', file=sys.stderr)
    return states + clocks
