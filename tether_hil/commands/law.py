"""``tether-hil law``: derive the tension law; with ``--state``, the controller's answer."""
from __future__ import annotations

import argparse
import re

from tether_hil.commands.common import add_params_options, finite_float, print_result
from tether_rig.names import STATE_NAMES

HELP = 'derive the tension law and print it'
NUMBER_LIKE = re.compile(r'^-\.?\d')  # '-1.2e-05' is a value, not an option


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    parser.add_argument('--state', type=finite_float, nargs=len(STATE_NAMES), default=None,
                        metavar=tuple(STATE_NAMES),
                        help='full state (absolute theta and l, SI units): print the tension '
                             'T [N] the controller would send (key tension_N), fail-safe '
                             'included')
    # argparse reads only '-1' and '-1.5' as numbers; no option of this verb starts with a
    # digit, so any word that does is a (negative) number
    parser._negative_number_matcher = NUMBER_LIKE


def main(args: argparse.Namespace) -> int:
    from tether_controller.law import derive
    from tether_controller.params import load_controller_config
    from tether_controller.safe import safe_command

    law = derive(load_controller_config(args.params_file))
    result = law.summary()
    if args.state is not None:
        command = safe_command(law, args.state)
        result['state'] = dict(zip(STATE_NAMES, args.state))
        result['tension_N'] = command.tension
        result['tension_clamped'] = command.clamped
        result['fail_safe'] = command.fail_safe
    print_result(result, args.json, f'law derived from {args.params_file}')
    return 0
