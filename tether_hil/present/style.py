"""One look for every figure: the non-interactive backend, one colour per law wherever it
is drawn (no law's colour means anything else), one colour and marker per outcome, the
units of the dispersed parameters, and legends that never sit on the data."""
from __future__ import annotations

from types import ModuleType

from tether_hil.analysis.compare import OPTIMAL
from tether_hil.present.bag_info import unit_of
from tether_rig.params import SHARED_PARAMS
from tether_sim.model import STATE_NAMES
from tether_sim.params import PLANT_PARAMS

LAW_COLOURS = {OPTIMAL: 'black', 'linear': 'tab:gray', 'rupp': 'tab:brown',
               'centre_manifold': 'tab:blue', 'tuned': 'tab:green', 'scheduled': 'tab:red',
               'pump': 'tab:purple', 'mpc': 'goldenrod'}
OTHER_LAW = 'tab:olive'  # a law this table does not name
OUTCOME_COLOURS = {'converged': 'tab:cyan', 'not converged': 'tab:orange',
                   'failed': 'tab:pink'}
OUTCOME_MARKERS = {'converged': 'o', 'not converged': '^', 'failed': 'x'}
STATE_UNITS = dict(zip(STATE_NAMES, ('rad', 'rad/s', 'rad', 'rad/s', 'm', 'm/s')))
# units the parameter tables' descriptions do not give in brackets
UNITS = {'command_delay_periods': 'control periods', 'command_drop_probability': '-'}
OUTSIDE_RIGHT = {'loc': 'upper left', 'bbox_to_anchor': (1.01, 1.0), 'borderaxespad': 0.0}


def law_colour(name: str) -> str:
    return LAW_COLOURS.get(name, OTHER_LAW)


def parameter_unit(name: str) -> str:
    """The unit of a plant parameter or of one element of a state-vector parameter
    (``initial_offset.phi`` -> rad), from the tables' descriptions; '' if none is known."""
    base, _, element = name.partition('.')
    if element in STATE_UNITS:
        return STATE_UNITS[element]
    spec = next((s for s in SHARED_PARAMS + PLANT_PARAMS if s.name == base), None)
    return UNITS.get(base) or ('' if spec is None else unit_of(spec))


def pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the Agg backend (files, never a window), loaded on first use."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt
