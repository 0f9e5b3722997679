"""Progress on a terminal.
"""
from __future__ import annotations

import sys
import time
from typing import Optional

from tether_hil.offline.trajectory import Progress


def terminal_progress(label: str, stream=None, unit: str = 'steps') -> Optional[Progress]:
    """A progress line on a terminal (None when not a TTY, so logs stay clean)."""
    stream = sys.stderr if stream is None else stream
    if not stream.isatty():
        return None
    last = [0.0]

    def show(done: int, total: int) -> None:
        now = time.monotonic()
        if done < total and now - last[0] < 0.25:
            return
        last[0] = now
        stream.write(f'\r{label}: {100.0 * done / total:5.1f} % ({done}/{total} {unit})')
        if done == total:
            stream.write('\n')
        stream.flush()
    return show
