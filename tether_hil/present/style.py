"""One look for every figure: the non-interactive backend, and one colour per law and per
outcome wherever it is drawn."""
from __future__ import annotations

from types import ModuleType

from tether_hil.analysis.compare import OPTIMAL

LAW_COLOURS = {OPTIMAL: 'black', 'linear': 'tab:gray', 'rupp': 'tab:brown',
               'centre_manifold': 'tab:blue', 'tuned': 'tab:green', 'scheduled': 'tab:red',
               'pump': 'tab:purple'}
OUTCOME_COLOURS = {'converged': 'tab:green', 'not converged': 'tab:orange',
                   'failed': 'tab:red'}
LAW_MARKERS = 'o^sDv'


def pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the Agg backend (files, never a window), loaded on first use."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt
