"""The bag's law record in the replay: the law rebuilt from it (:func:`recorded_law`, for
the controller replay) and how far it lies from a fresh derivation (:func:`rounding_apart`,
for the law record check: float rounding of another machine, or a changed record).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Mapping, Optional

from tether_controller.law import TensionLaw
from tether_controller.law.pump import make_pump
from tether_hil.bag.format import shorten
from tether_rig.errors import ConfigError

# what the law record must hold to rebuild the law's tension (:func:`recorded_law`)
LAW_KEYS = {'a1': 0, 'k': 4, 'n_bar': 0, 'u20': 0, 'u11': 0, 'u02': 0, 'lambda': 0,
            'predicted_decay_per_orbit': 0}  # key -> list length, 0: a number
SCHEDULE_KEYS = {'schedule_fraction': 0, 'n_bar_max': 0, 'u_at_n_bar_0': 3, 'u_per_n_bar': 3,
                 'w_at_n_bar_0': 3, 'w_per_n_bar': 3}
PUMP_KEYS = {'pump_settle_k': 4}
LAW_RTOL = 1e-9  # law record vs a fresh derivation: float rounding of another machine
# law record keys that echo parameters (not derived): held equal even across machines
PARAMETER_KEYS = frozenset({'law', 'm_bar', 'p_bar', 'tension_band_N', 'schedule_fraction',
                            'n_bar_max', 'pump_gain', 'pump_phase', 'pump_on_amplitude',
                            'pump_off_amplitude', 'pump_settle_poles', 'pump_shape'})


def recorded_law(record: Optional[Mapping[str, Any]], law: TensionLaw) -> TensionLaw:
    """``law`` (derived from the recorded parameters) with every number its tension reads
    taken from the law record instead: K, a1, u20..u02 (law scheduled: the schedule's
    u and w coefficients, fraction, n_bar_max, swing limits; law pump: K_settle), exactly,
    as JSON floats round-trip. The physics (m, u, theta_eq, l*) comes from the recorded
    parameters. ConfigError if the record is missing, of another law, or lacks a number.
    """
    if record is None:
        raise ConfigError('the bag has no law record')
    if record.get('law') != law.config.law:
        raise ConfigError(f'the law record is of law {shorten(repr(record.get("law")), 40)}, '
                          f'the recorded parameters configure law {law.config.law}')
    wanted = dict(LAW_KEYS, **(SCHEDULE_KEYS if law.schedule is not None else {}),
                  **(PUMP_KEYS if law.pump is not None else {}))
    swing = record.get('schedule_swing_limits_N')

    bad = [key for key, n in wanted.items() if not (
        _finite_number(record.get(key)) if n == 0 else isinstance(record.get(key), list)
        and len(record[key]) == n and all(map(_finite_number, record[key])))]
    if law.schedule is not None and not (isinstance(swing, dict) and all(
            _finite_number(swing.get(side)) for side in ('pull', 'slack'))):
        bad.append('schedule_swing_limits_N')
    if bad:
        raise ConfigError(f'the law record lacks or mistypes {shorten(", ".join(bad))}')
    rec = {key: (float(record[key]) if n == 0 else tuple(map(float, record[key])))
           for key, n in wanted.items()}
    a1 = rec['a1']
    schedule = pump = None
    if law.schedule is not None:
        schedule = replace(law.schedule, a1=a1, fraction=rec['schedule_fraction'],
                           n_bar_max=rec['n_bar_max'], sign=1.0 if rec['n_bar'] > 0.0 else -1.0,
                           u_at_0=rec['u_at_n_bar_0'], u_per_n_bar=rec['u_per_n_bar'],
                           w_at_0=rec['w_at_n_bar_0'], w_per_n_bar=rec['w_per_n_bar'],
                           swing_limits=(float(swing['pull']), float(swing['slack'])))
    if law.pump is not None:
        pump = make_pump(law.config, a1, law.system.nominal_acceleration(),
                         rec['pump_settle_k'])
    return replace(law, a1=a1, gains=rec['k'], n_bar=rec['n_bar'],
                   quadratic=(rec['u20'], rec['u11'], rec['u02']), lam=rec['lambda'],
                   predicted_decay_per_orbit=rec['predicted_decay_per_orbit'],
                   schedule=schedule, pump=pump)


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _finite_number(x: Any) -> bool:
    return _number(x) and math.isfinite(x)


def rounding_apart(a: Any, b: Any, scale: float = 0.0) -> Optional[float]:
    """How far two JSON values lie apart by float rounding: the largest relative difference
    of their numbers, or None if they differ otherwise (keys, lengths, types, non-numeric
    values, non-finite numbers).

    A number is compared with itself, |a - b| / max(|a|, |b|); one that is noise against
    the largest number beside it in its list or object (``scale``: both below ``LAW_RTOL``
    of it, e.g. an eta coefficient that is zero by symmetry) counts as 0.
    """
    if _number(a) and _number(b):
        if a == b:
            return 0.0
        if not (math.isfinite(a) and math.isfinite(b)):
            return None
        size = max(abs(a), abs(b))
        return 0.0 if size <= LAW_RTOL * scale else abs(a - b) / size
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return None
        pairs = [(a[k], b[k]) for k in a]
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return None
        pairs = list(zip(a, b))
    else:
        return 0.0 if a == b else None
    inner = max((abs(x) for pair in pairs for x in pair if _finite_number(x)),
                default=0.0)
    parts = [rounding_apart(x, y, inner) for x, y in pairs]
    return None if None in parts else max(parts, default=0.0)
