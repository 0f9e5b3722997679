"""``tether-hil``: offline tools that share the nodes' code paths.

The parser is built from the verbs of :mod:`tether_hil.commands` (one module each). Only
the project's own errors (:class:`tether_rig.errors.TetherHilError`) are caught, each as
one line: bad input exits with status 2, a damaged or edited bag with 1 (as a failed
check), a solver or a run that failed (``SolverError``, ``RunError``) with 3. Anything else
is a bug and keeps its traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from pathlib import Path
from typing import Sequence

from tether_hil.commands import VERBS
from tether_hil.commands.common import (EXIT_CHECK_FAILED, EXIT_FAILURE, EXIT_USAGE,
                                        default_params_file)
from tether_rig.entry import Stopped, ignoring_stop_signals, release_early, stop_raises
from tether_rig.errors import DamagedBagError, RunError, SolverError, TetherHilError, shorten
from tether_rig.process import interrupted

EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell tool killed by a closed pipe returns


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='tether-hil', description=__doc__.splitlines()[0],
                                     allow_abbrev=False)  # --orbit is no --orbits
    sub = parser.add_subparsers(dest='command', required=True)
    for verb in VERBS:
        module = importlib.import_module(f'tether_hil.commands.{verb}')
        p = sub.add_parser(verb, help=module.HELP, description=module.HELP, allow_abbrev=False)
        module.add_arguments(p)
        p.set_defaults(main=module.main)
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
    args = build_parser().parse_args(argv)
    early = release_early()  # a stop signal during the imports (tether_rig.entry)
    if early is not None:
        print(f'tether-hil: {interrupted(early)}', file=sys.stderr)
        return 128 + early
    try:
        with stop_raises():
            if getattr(args, 'params_file', 'absent') is None:
                args.params_file = default_params_file()
            return args.main(args)
    except (SolverError, RunError) as err:
        print(f'tether-hil: failed: {shorten(str(err))}', file=sys.stderr)
        return EXIT_FAILURE
    except TetherHilError as err:  # one line, whatever the library quoted
        print(f'tether-hil: error: {shorten(str(err))}', file=sys.stderr)
        return EXIT_CHECK_FAILED if isinstance(err, DamagedBagError) else EXIT_USAGE
    except (KeyboardInterrupt, Stopped) as stop:  # Stopped: SIGTERM, SIGHUP
        signum = getattr(stop, 'signum', signal.SIGINT)
        with ignoring_stop_signals():  # a second Ctrl-C cannot cut the line short
            print(f'tether-hil: {interrupted(signum)}', file=sys.stderr)
        return 128 + signum
    except BrokenPipeError:  # the reader of stdout has gone (| head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # for the exit flush
        return EXIT_BROKEN_PIPE


if __name__ == '__main__':
    sys.exit(main())
