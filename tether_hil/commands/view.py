"""``tether-hil view BAG``: the bag's 3-D scene and plots as a web page on this machine."""
from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from tether_hil.commands.common import bounded_int, check_output_file

HELP = 'a bag as a web page (3-D scene, phi, theta, l - l*, T against the band), served here'
DEFAULT_PORT = 8080
MAX_PORT = 65535


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('directory', type=Path, help='the bag folder')
    parser.add_argument('--host', default='127.0.0.1',
                        help='address to serve on (default 127.0.0.1: this machine only)')
    parser.add_argument('--port', type=bounded_int(0, MAX_PORT), default=DEFAULT_PORT,
                        help=f'port to serve on (default {DEFAULT_PORT}; 0: a free one)')
    parser.add_argument('-o', '--output', type=Path, default=None, metavar='HTML',
                        help='write the page to this file instead of serving it')


def main(args: argparse.Namespace) -> int:
    from tether_hil.present.web import ViewServer, page_data, page_html

    if args.output is not None:
        check_output_file(args.output, '-o')
    data = page_data(args.directory)
    if args.output is not None:
        args.output.write_text(page_html(data))
        print(f'wrote {args.output}')
        return 0
    server = ViewServer(data, args.host, args.port)

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    # also when started in the background of a script, where SIGINT comes in ignored
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, stop)
    with server:
        print(f'serving {args.directory} on {server.url} (Ctrl-C stops)', flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            print(f'stopped serving {args.directory}', file=sys.stderr)
    return 0
