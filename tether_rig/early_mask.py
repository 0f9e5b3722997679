"""Run by ``a0_tether_hil_signals.pth`` as the interpreter starts (before the ROS wheels'
bootstrapper, whose ``.pth`` re-executes Python): in the rig's console scripts only
(:mod:`tether_rig.entry`), the stop signals are blocked, so one that arrives during the
interpreter's start-up or that re-exec (the signal mask survives ``exec``) waits for
:func:`tether_rig.entry.catch_early`, which unblocks them once its handler is in. Any
other program of this Python is left alone. Only built-in modules (``_signal``: the
``signal`` module's enums take ~0.1 s to build on a loaded machine); never raises.
"""
import _signal
import os
import sys


def _is_rig_program(argv: list) -> bool:
    """Whether ``argv`` runs a console script of this package (``tether_rig.entry``)."""
    if len(argv) < 2 or os.path.basename(argv[1]) not in {
            'plant', 'controller', 'recorder', 'view', 'plant_recorder', 'tether-hil'}:
        return False
    try:
        with open(argv[1], 'rb') as script:
            return b'from tether_rig.entry import ' in script.read(4096)
    except OSError:
        return False


if _is_rig_program(getattr(sys, 'orig_argv', [])):
    _signal.pthread_sigmask(_signal.SIG_BLOCK, (_signal.SIGINT, _signal.SIGTERM,
                                                _signal.SIGHUP))
