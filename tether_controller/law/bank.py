"""The law on arrays: :class:`LawBank` evaluates many trajectories at once (Monte Carlo,
tuning, region of attraction), each under one of several derived laws.

It reads the same named :class:`tether_controller.law.tension_law.Coefficients` as the
scalar :meth:`TensionLaw.tension` and mirrors its expression (eq. (7) plus m u~) operation
for operation, so IEEE arithmetic gives the same bits elementwise; theta~ is wrapped by
:func:`remainder_array`, which equals ``math.remainder``.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from tether_controller.law.schedule import Schedule
from tether_rig.errors import ConfigError

if TYPE_CHECKING:  # the law module builds banks; a bank only reads laws
    from tether_controller.law.tension_law import TensionLaw

TWO_PI = 2.0 * math.pi  # as the scalar law wraps theta~


def remainder_array(x: np.ndarray, y: float) -> np.ndarray:
    """math.remainder(x, y) on an array, exactly (fmod is exact, and so is the +-y shift by
    Sterbenz's lemma); an exact tie |x| = (k + 1/2) y may differ in sign from it."""
    r = np.fmod(x, y)
    half = 0.5 * y
    return np.where(r > half, r - y, np.where(r < -half, r + y, r))


class LawBank:
    """Tensions of many trajectories at once, trajectory i under ``laws[which[i]]``.

    Mirrors :meth:`TensionLaw._evaluate` (law pump: ``_evaluate_pump``) operation for
    operation (IEEE arithmetic gives the
    same bits elementwise; remainder by :func:`remainder_array`), so a batch run follows
    the scalar one. The laws must share the tension limits; their systems may differ (a
    dispersed campaign derives one law per sampled system): every coefficient, the
    system's m, u, theta_eq, l* and 1 / a1 included, is read per trajectory.
    """

    def __init__(self, laws: Sequence[TensionLaw], which: np.ndarray) -> None:
        self.laws = tuple(laws)
        self.which = np.asarray(which, dtype=np.intp)
        if not self.laws:
            raise ConfigError('LawBank needs at least one law')
        first = self.laws[0]
        if any(law.config.law == 'mpc' for law in self.laws):
            raise ConfigError('law mpc re-plans from the states it has seen (it has memory): '
                              'it runs one trajectory at a time (simulate, run), not in a '
                              'batch (roa, robustness, tune, campaign)')
        for law in self.laws[1:]:
            if law.limits != first.limits:
                raise ConfigError('LawBank: the laws must share the tension limits')
        if self.which.size and not 0 <= self.which.min() <= self.which.max() < len(laws):
            raise ConfigError(f'LawBank: law index out of range 0..{len(laws) - 1}')
        table = np.array([(c.m, c.u, c.theta_eq, c.l_star, c.inv_a1, c.k1, c.k2, c.k3, c.k4,
                           c.u20, c.u11, c.u02, c.du20, c.du11, c.du02)
                          for c in (law.coefficients for law in self.laws)])
        # per trajectory: m, u, theta_eq, l_star, inv_a1, k1..k4, u20, u11, u02, du20, ...
        self.columns = tuple(table[self.which].T)
        scheduled = np.array([law.schedule is not None for law in self.laws])
        self.scheduled_rows = np.flatnonzero(scheduled[self.which])
        if self.scheduled_rows.size:  # their schedules' tables (Schedule.n_bar_rows)
            rows = np.array([law.schedule.row() if law.schedule is not None else (0.0,) * 18
                             for law in self.laws])
            self.schedule_columns = tuple(rows[self.which[self.scheduled_rows]].T)
        self.pumped = tuple((law.pump, np.flatnonzero(self.which == j))
                            for j, law in enumerate(self.laws) if law.pump is not None)
        self.limits = first.limits

    def take(self, keep: np.ndarray) -> 'LawBank':
        """The bank for the trajectories ``keep`` (indices or a mask), in that order."""
        return LawBank(self.laws, self.which[keep])

    def tension(self, x) -> np.ndarray:
        """Unclamped T [N] for six state arrays (absolute theta and l)."""
        (m, u, theta_eq, l_star, inv_a1, k1, k2, k3, k4, u20, u11, u02, du20, du11,
         du02) = self.columns
        phi, wphi, th, wth, ln, v = x
        rows = self.scheduled_rows
        if rows.size:
            r = wphi[rows] * inv_a1[rows]
            n = Schedule.n_bar_rows(self.schedule_columns, phi[rows] * phi[rows] + r * r)
            u20, u11, u02 = u20.copy(), u11.copy(), u02.copy()
            u20[rows] = u20[rows] + n * du20[rows]
            u11[rows] = u11[rows] + n * du11[rows]
            u02[rows] = u02[rows] + n * du02[rows]
        dth = remainder_array(th - theta_eq, TWO_PI)
        t = m * (-u - k1 * dth - k2 * wth - k3 * (ln - l_star) - k4 * v
                 + u20 * phi * phi + u11 * phi * wphi + u02 * wphi * wphi)
        for pump, rows in self.pumped:  # as TensionLaw._evaluate_pump (u~ = 0 there)
            w, f = pump.terms_array(phi[rows], wphi[rows], dth[rows], wth[rows], ln[rows],
                                    v[rows])
            s1, s2, s3, s4 = pump.settle
            r = 1.0 - w
            t[rows] = m[rows] * (-u[rows] - (w * k1[rows] + r * s1) * dth[rows]
                                 - (w * k2[rows] + r * s2) * wth[rows]
                                 - (w * k3[rows] + r * s3) * (ln[rows] - l_star[rows])
                                 - (w * k4[rows] + r * s4) * v[rows] + f)
        return t

    def command(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(T clamped to the limits [N], clamped mask), as TensionLimits.clamp elementwise;
        a non-finite T stays NaN (the scalar command raises): the caller masks it."""
        t = self.tension(x)
        lo, hi = -self.limits.tension_max, -self.limits.tension_min
        with np.errstate(invalid='ignore'):
            clamped = (t < lo) | (t > hi)
        return np.where(np.isfinite(t), np.clip(t, lo, hi), np.nan), clamped
