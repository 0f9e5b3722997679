"""Law ``scheduled`` (beyond the paper): n_bar follows the out-of-plane amplitude.

n_bar(A) is the largest |n_bar| <= n_bar_max whose quadratic tension swing fits
``schedule_fraction`` of the band on each side of the nominal tension (:class:`Schedule`,
built by :func:`derive_schedule`). The swing bounded is that of the tension the law
commands on the centre manifold: eq. (7) plus m u~ with xi = eta z^2, whose quadratic part
is m (u~ - K eta) z^2 =: m w z^2 (the in-plane feedback answers u~ and cancels about half of
it). u~, eta, w and lambda are affine in n_bar, as the invariance equations (22)-(24) are
linear in the free parameters; on the linear libration the extremes of w over the phase
have the closed form of :func:`swing_form` (analytic, no phase grid). With |n_bar| ~ 1/A^2,
the averaged d(A^2)/dt = lambda a1^3 A^4 (step 4 of :mod:`tether_controller.law.derivation`)
becomes d(A^2)/dt ~ -rate A^2: exponential decay. Method and limits:
``docs/beyond_the_paper.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from tether_controller.law.derivation import decay_per_orbit, manifold_feedback
from tether_controller.params import ControllerConfig
from tether_rig.errors import ConfigError, SolverError

Manifold = Callable[[float], tuple[np.ndarray, np.ndarray, float]]  # n_bar -> (eta, u~, lambda)
SIDES = ('pull', 'slack')  # -T above the nominal (towards tension_max), below (tension_min)


def swing_form(u: Sequence[float], a1: float) -> tuple[float, float]:
    """(P, S) with max and min of the quadratic form u over one libration of amplitude 1
    at P +- S (u = (u20, u11, u02) per phi^2, phi omega_phi, omega_phi^2: u~ or w).

    On the linear libration z = A (cos s, -a1 sin s), u . z^2 = A^2 (alpha cos^2 s + beta
    cos s sin s + gamma sin^2 s) with (alpha, beta, gamma) = (u20, -a1 u11, a1^2 u02), whose
    extremes over the phase s are exactly P +- S, P = (alpha + gamma) / 2,
    S = |((alpha - gamma) / 2, beta / 2)|.
    """
    alpha, beta, gamma = u[0], -a1 * u[1], a1 * a1 * u[2]
    return 0.5 * (alpha + gamma), math.hypot(0.5 * (alpha - gamma), 0.5 * beta)


@dataclass(frozen=True)
class Schedule:
    """n_bar(A) of law ``scheduled``: the largest |n_bar| whose quadratic swing fits the band.

    The law commands u~ = u_at_0 + n_bar u_per_n_bar; on the manifold xi = eta z^2 its
    tension's quadratic part is -T - T* = -m w z^2 with w = u~ - K eta = w_at_0 + n_bar
    w_per_n_bar (all affine: eqs. 23-24 are linear in the free parameters). w > 0 slackens
    the tether (-T = m (u + K xi - u~)), so at amplitude A the slack swing is
    m A^2 max_s q(s) and the pull swing m A^2 max_s (-q(s)), q = w . z^2 over the libration
    phase s, in closed form (:func:`swing_form`); both are convex in nu = |n_bar|, so each
    bound m A^2 g(nu) <= swing_limit holds on an interval of nu whose upper end solves a
    quadratic (``_nu_limit``). The schedule is n_bar = sign * clip(min over the sides of that
    end, 0, n_bar_max): n_bar_max below the knee amplitude, ~1/A^2 above it, 0 above the
    fallback amplitude where even n_bar = 0 swings too far. Pure float arithmetic:
    deterministic, replayable bit for bit.
    """

    a1: float  # [rad/s]
    mass: float  # [kg]
    fraction: float  # schedule_fraction
    n_bar_max: float  # bound on |n_bar| [s^2/rad]
    sign: float  # +1.0 or -1.0: the sign of n_bar that makes lambda < 0
    u_at_0: tuple[float, float, float]  # u~ coefficients at n_bar = 0 [m/s^2 per monomial]
    u_per_n_bar: tuple[float, float, float]  # their change per unit n_bar
    w_at_0: tuple[float, float, float]  # w = u~ - K eta at n_bar = 0 (what is bounded)
    w_per_n_bar: tuple[float, float, float]  # its change per unit n_bar
    swing_limits: tuple[float, float]  # (pull, slack): fraction x band either side [N]
    lambda_per_n_bar: float  # d lambda / d n_bar [s^2 per s^2/rad]

    def __post_init__(self) -> None:
        a1 = self.a1
        du = tuple(self.sign * c for c in self.w_per_n_bar)  # along nu = |n_bar|
        alpha, beta, gamma = self.w_at_0[0], -a1 * self.w_at_0[1], a1 * a1 * self.w_at_0[2]
        dalpha, dbeta, dgamma = du[0], -a1 * du[1], a1 * a1 * du[2]
        p0, q0, r0 = 0.5 * (alpha + gamma), 0.5 * (alpha - gamma), 0.5 * beta
        p1, q1, r1 = 0.5 * (dalpha + dgamma), 0.5 * (dalpha - dgamma), 0.5 * dbeta
        qa = q1 * q1 + r1 * r1 - p1 * p1
        if not qa > 1e-12 * (q1 * q1 + r1 * r1):
            raise ConfigError('law scheduled: the n_bar part of the quadratic tension does '
                              'not change sign over a libration, so its swing cannot be '
                              f'bounded on both sides (w_per_n_bar = {list(self.w_per_n_bar)!r})')
        # per side (pull: max(-q) = -P + S; slack: max(q) = P + S):
        # (P0, P1, y = limit / m, Q0 Q1 + R0 R1, Q0^2 + R0^2, qa)
        sides = tuple((flip * p0, flip * p1, limit / self.mass, q0 * q1 + r0 * r1,
                       q0 * q0 + r0 * r0, qa)
                      for flip, limit in zip((-1.0, 1.0), self.swing_limits))
        object.__setattr__(self, '_sides', sides)
        object.__setattr__(self, '_slopes', tuple(  # d g / d nu as nu -> infinity
            flip * p1 + math.hypot(q1, r1) for flip in (-1.0, 1.0)))
        g_p, g_s = self.swing_per_a2(self.sign * self.n_bar_max)  # at the cap, per A^2
        object.__setattr__(self, '_fast', (g_p, sides[0][2], g_s, sides[1][2]))

    def swing_per_a2(self, n_bar: float) -> tuple[float, float]:
        """(pull, slack) max of -w and w over a libration, per A^2 [m/s^2 / rad^2]."""
        w = tuple(c0 + n_bar * c1 for c0, c1 in zip(self.w_at_0, self.w_per_n_bar))
        p, s = swing_form(w, self.a1)
        return -p + s, p + s

    def swing(self, n_bar: float, amplitude: float) -> tuple[float, float]:
        """(pull, slack) quadratic tension swing on the manifold, m A^2 max(-+w) [N], at
        amplitude A [rad]."""
        return tuple(self.mass * (amplitude * amplitude) * g for g in self.swing_per_a2(n_bar))

    @staticmethod
    def _nu_limit(side: tuple[float, ...], a2: float) -> float:
        """Largest nu >= 0 with A^2 g(nu) <= y on one side, 0 if none: P(nu) + sqrt(Q(nu)^2
        + R(nu)^2) = c = y / A^2 squared is qa nu^2 + qb nu + qc = 0 (its larger root, the
        rising branch of the convex g when c - P(nu) >= 0)."""
        p0, p1, y, qq, q00, qa = side
        e = y / a2 - p0
        qb = 2.0 * (qq + p1 * e)
        qc = q00 - e * e
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0:
            return 0.0
        sq = math.sqrt(disc)
        root = (sq - qb) / (2.0 * qa) if qb <= 0.0 else 2.0 * qc / (-qb - sq)
        return root if e - p1 * root >= 0.0 else 0.0

    def n_bar(self, a2: float) -> float:
        """The scheduled n_bar for A^2 = phi^2 + (omega_phi / a1)^2 [rad^2]."""
        g_p, y_p, g_s, y_s = self._fast
        if a2 * g_p <= y_p and a2 * g_s <= y_s:
            return self.sign * self.n_bar_max
        pull, slack = self._sides
        nu = min(self.n_bar_max, self._nu_limit(pull, a2), self._nu_limit(slack, a2))
        return self.sign * max(0.0, nu)

    @staticmethod
    def _nu_limit_array(side: tuple[float, ...], a2: np.ndarray) -> np.ndarray:
        """:meth:`_nu_limit` on an array, operation for operation (``a2`` > 0)."""
        p0, p1, y, qq, q00, qa = side
        e = y / a2 - p0
        qb = 2.0 * (qq + p1 * e)
        qc = q00 - e * e
        disc = qb * qb - 4.0 * qa * qc
        sq = np.sqrt(np.maximum(disc, 0.0))
        rising = qb <= 0.0
        root = np.where(rising, (sq - qb) / (2.0 * qa),
                        2.0 * qc / np.where(rising, -1.0, -qb - sq))
        return np.where((disc >= 0.0) & (e - p1 * root >= 0.0), root, 0.0)

    def row(self) -> tuple[float, ...]:
        """What :meth:`n_bar_rows` reads of this schedule: its row of a bank's table."""
        return (self.n_bar_max, self.sign, *self._fast, *self._sides[0], *self._sides[1])

    @classmethod
    def n_bar_rows(cls, columns: Sequence, a2: np.ndarray) -> np.ndarray:
        """:meth:`n_bar` on an array of A^2, ``a2[i]`` under the schedule of row i:
        ``columns`` are the 18 entries of :meth:`row`, each a number (one schedule for
        all) or an array like ``a2`` (a bank of laws derived for different systems)."""
        n_bar_max, sign, g_p, y_p, g_s, y_s = columns[:6]
        nu = np.array(np.broadcast_to(n_bar_max, a2.shape), dtype=float)
        slow = ~((a2 * g_p <= y_p) & (a2 * g_s <= y_s))
        if slow.any():
            def pick(c):
                return c[slow] if np.ndim(c) else c
            a = a2[slow]
            pull, slack = tuple(map(pick, columns[6:12])), tuple(map(pick, columns[12:18]))
            nu[slow] = np.maximum(0.0, np.minimum(np.minimum(
                pick(n_bar_max), cls._nu_limit_array(pull, a)), cls._nu_limit_array(slack, a)))
        return sign * nu

    def n_bar_array(self, a2: np.ndarray) -> np.ndarray:
        """:meth:`n_bar` on an array of A^2."""
        return self.n_bar_rows(self.row(), a2)

    def summary(self, orbit_rate: float) -> dict:
        """The schedule's keys in :meth:`TensionLaw.summary` (see docs/beyond_the_paper.md)."""
        ys = [side[2] for side in self._sides]
        n_a2 = min(y / g for y, g in zip(ys, self._slopes))  # |n_bar| A^2 above the knee
        knee = min(y / g for y, g in zip(ys, self._fast[::2]) if g > 0.0)
        fallback = [y / g for y, g in zip(ys, self.swing_per_a2(0.0)) if g > 0.0]
        return {
            'schedule_fraction': self.fraction,
            'n_bar_max': self.n_bar_max,
            'schedule_swing_limits_N': dict(zip(SIDES, self.swing_limits)),
            'schedule_n_bar_times_A2': self.sign * n_a2,
            'schedule_knee_amplitude_deg': math.degrees(math.sqrt(knee)),
            'schedule_fallback_amplitude_deg': (math.degrees(math.sqrt(min(fallback)))
                                                if fallback else None),
            'schedule_rate_per_orbit': decay_per_orbit(self.lambda_per_n_bar * self.sign
                                                       * n_a2, self.a1, orbit_rate),
            'u_at_n_bar_0': list(self.u_at_0),
            'u_per_n_bar': list(self.u_per_n_bar),
            'w_at_n_bar_0': list(self.w_at_0),
            'w_per_n_bar': list(self.w_per_n_bar),
        }


def derive_schedule(config: ControllerConfig, a1: float, gains: Sequence[float],
                    manifold: Manifold) -> Schedule:
    """The :class:`Schedule` of law scheduled; ``manifold(n_bar)`` -> (eta, u~, lambda),
    ``gains`` K1..K4 of eq. (7).

    eta, u~ and lambda are affine in n_bar (eqs. 23-24 are linear in the free parameters),
    so two solves give them, and w = u~ - K eta, for every n_bar. ConfigError if lambda >= 0
    at n_bar_max or the band has no room on one side of the nominal tension.
    """
    sys_, lim = config.system, config.limits
    fraction, n_bar_max = config.schedule
    eta0, u0, lam0 = manifold(0.0)
    eta1, u1, lam1 = manifold(n_bar_max)  # a step of n_bar's scale keeps differences exact
    w0, w1 = manifold_feedback(u0, gains, eta0), manifold_feedback(u1, gains, eta1)
    slope = (lam1 - lam0) / n_bar_max
    if slope == 0.0:
        raise SolverError('lambda does not depend on n_bar for this plant')
    sign = -1.0 if slope > 0.0 else 1.0
    lam_cap = lam0 + slope * sign * n_bar_max
    if not lam_cap < 0.0:
        raise ConfigError(f'law scheduled: lambda = {lam_cap:.6g} >= 0 at n_bar = '
                          f'{sign * n_bar_max:.6g}: n_bar_max = {n_bar_max!r} is too small to '
                          f'decay (lambda = 0 at n_bar = {-lam0 / slope:.6g})')
    nominal = sys_.nominal_tension_magnitude()
    room = (lim.tension_max - nominal, nominal - lim.tension_min)
    for side, r in zip(SIDES, room):
        if not r > 0.0:
            raise ConfigError(f'law scheduled: the tension band [{lim.tension_min:g}, '
                              f'{lim.tension_max:g}] N leaves no room to {side} beyond the '
                              f'nominal {nominal:.6g} N')
    return Schedule(a1=a1, mass=sys_.subsatellite_mass, fraction=fraction,
                    n_bar_max=n_bar_max, sign=sign, u_at_0=tuple(float(c) for c in u0),
                    u_per_n_bar=tuple(float((c1 - c0) / n_bar_max) for c0, c1 in zip(u0, u1)),
                    w_at_0=tuple(float(c) for c in w0),
                    w_per_n_bar=tuple(float((c1 - c0) / n_bar_max) for c0, c1 in zip(w0, w1)),
                    swing_limits=tuple(fraction * r for r in room), lambda_per_n_bar=slope)
