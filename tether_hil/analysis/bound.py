"""The time-optimal bound a run is measured against (``simulate``/``run --optimal``): a
number of orbits, or the bag ``tether-hil optimal --bag`` wrote (its profile record's
``orbits_to_target``), and the run's ratio to it."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

from tether_rig.errors import ConfigError


def bound_orbits(text: str) -> float:
    """The bound [orbits] that ``--optimal`` names: a finite number > 0, or an optimum's bag."""
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None:
        from tether_hil.bag import read_bag

        path = Path(text)
        if not path.is_dir():
            raise ConfigError(f'--optimal {text!r}: must be a number of orbits > 0 or the bag '
                              'folder of tether-hil optimal --bag')
        profile = read_bag(path).profile
        value = None if profile is None else profile.get('orbits_to_target')
        if value is None:
            raise ConfigError(f'--optimal {text}: the bag holds no optimum that reaches its '
                              'target (no profile record of tether-hil optimal --bag)')
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigError(f'--optimal {text!r}: must be a finite number of orbits > 0 (the '
                          'bound of tether-hil optimal for this case)')
    return float(value)


def ratio_keys(summary: dict, bound: Optional[float]) -> dict:
    """``optimal_orbits`` and ``ratio_to_optimal`` (orbits_to_target over the bound; None
    when the run ends outside the box) for a run summary; empty without a bound."""
    if bound is None:
        return {}
    reached = summary.get('orbits_to_target')
    return {'optimal_orbits': bound,
            'ratio_to_optimal': None if reached is None else reached / bound}
