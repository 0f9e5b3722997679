"""The progress line of every long verb: what, how far, ETA.

On a terminal the line is redrawn in place (at most every ``REDRAW_S``); off a terminal (a
log, a pipe) a full line is printed at most every ``LOG_EVERY_S``, so a log shows that the
work goes on without filling up. Always on stderr: stdout is the results'.
"""
from __future__ import annotations

import sys
import time
from typing import Callable, Optional, TextIO

from tether_hil.offline.trajectory import Progress, duration_text

REDRAW_S = 0.25  # on a terminal [s]
LOG_EVERY_S = 10.0  # off a terminal [s]


def eta_text(seconds: Optional[float]) -> str:
    """``ETA 42 s`` / ``ETA 3.5 min`` (``ETA ?`` before a rate is known)."""
    return 'ETA ?' if seconds is None else f'ETA {duration_text(seconds)}'


def progress_line(label: str, unit: str = 'steps', stream: Optional[TextIO] = None,
                  detail: Optional[Callable[[int], str]] = None,
                  clock: Callable[[], float] = time.monotonic) -> Progress:
    """A ``(done, total)`` callback that shows ``label: 42.0 % (42/100 steps), ETA 12 s``.

    The ETA is the rate since the first call (so start-up time does not count);
    ``detail(done)`` adds text after the count (``run``: orbits, steps/s).
    """
    stream = sys.stderr if stream is None else stream
    tty = stream.isatty()
    first: list[tuple[float, int]] = []
    last = [-float('inf')]

    def show(done: int, total: int) -> None:
        now = clock()
        if not first:
            first.append((now, done))
            last[0] = now if not tty else last[0]  # off a terminal: the first line in 10 s
        finished = done >= total
        if now - last[0] < (REDRAW_S if tty else LOG_EVERY_S) and not (finished and tty):
            return
        last[0] = now
        t0, k0 = first[0]
        rate = (done - k0) / (now - t0) if now > t0 and done > k0 else 0.0
        eta = 0.0 if finished else ((total - done) / rate if rate > 0.0 else None)
        extra = '' if detail is None else f', {detail(done)}'
        text = (f'{label}: {100.0 * done / total:5.1f} % ({done}/{total} {unit}{extra}), '
                f'{eta_text(eta)}')
        stream.write(f'\r{text}   ' + ('\n' if finished else '') if tty else text + '\n')
        stream.flush()
    return show
