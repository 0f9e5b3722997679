"""The centre-manifold tension law of Ji & Gao (1993), derived from the plant model.

Coordinates (section 3): X = x - x_eq = (x, y, xi) with x = phi, y = omega_phi and
xi = (theta~, omega_theta, l~, v). The derivation works on the exact second-order Taylor
expansion of :func:`tether_sim.model.rhs` (jets, no copied appendix formulas), so it holds
for either equilibrium:

1. linear part, eq. (7): T = -m u + m (-K1 theta~ - K2 omega_theta - K3 l~ - K4 v); K from
   pole placement when not given; A^- (eq. 8) checked Hurwitz by its eigenvalues and by the
   Routh-Hurwitz conditions of eq. (9);
2. centre manifold xi = pi(x, y) to second order, eqs. (20)-(24): the 12 coefficients eta and
   the 3 of u~ solve the invariance equation, eq. (22), written for any plant as
   D(pi) A0 z = A^- pi(z) + e4 u~(z) + Q_xi(z, z), with the paper's free parameters
   eta_1^11 = m_bar, eta_1^02 = n_bar, eta_3^02 = p_bar fixed (the linear law fixes u~ = 0);
3. the reduced dynamics on the manifold, y' = -a1^2 x + c30 x^3 + c21 x^2 y + c12 x y^2 +
   c03 y^3, scaled as in eq. (11) (x_ = a1 x, tau = a1 t), give A21 = c21 / a1^3 and
   A03 = c03 / a1, and eq. (18) gives lambda = (A21 + 3 A03) / 4;
4. on average d(A^2)/dt = lambda a1^3 A^4 for the amplitude A^2 = phi^2 + (omega_phi / a1)^2,
   so 1/A^2 grows by -lambda a1^3 (2 pi / Omega) per orbit [rad^-2]: the predicted decay.

The quadratic feedback enters the tension as m u~ (u~ is an acceleration; the printed final
law drops the m).

Beyond the paper (``docs/beyond_the_paper.md``):

* ``rupp``: the classic length/length-rate law T = -m (u + Omega^2 (a l~ + b v / Omega)), i.e.
  the linear law with K = (0, 0, a Omega^2, b Omega), u~ = 0; the same Hurwitz check;
* ``scheduled``: n_bar follows the amplitude, n_bar(A) = the largest |n_bar| <= n_bar_max
  whose quadratic tension swing m max|u~| over a libration fits ``schedule_fraction`` of
  the band on each side of the nominal tension (:class:`Schedule`). With |n_bar| ~ 1/A^2,
  d(A^2)/dt = lambda a1^3 A^4 (step 4) becomes d(A^2)/dt ~ -rate A^2: exponential decay;
* :class:`LawBank`: the same tensions on arrays of states (Monte Carlo, tuning).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from tether_rig.errors import ConfigError
from tether_controller.params import MANIFOLD_LAWS, ControllerConfig
from tether_sim.model import (LENGTH, LENGTH_RATE, OMEGA_PHI, OMEGA_THETA, PHI, STATE_NAMES,
                              THETA, TetherSystem, taylor2)
from tether_sim.params import TensionLimits

MONOMIALS = ('phi^2', 'phi*omega_phi', 'omega_phi^2')  # column order of eta and u~
XI = (THETA, OMEGA_THETA, LENGTH, LENGTH_RATE)  # xi_1..xi_4 in the state vector
FREE_ETA = ((0, 1), (0, 2), (2, 2))  # (xi index, monomial): m_bar, n_bar, p_bar
STRUCTURE_RTOL = 1e-9  # what counts as an exact zero of the expansion, relative


@dataclass(frozen=True)
class Expansion:
    """The plant's second-order Taylor expansion at the equilibrium, in section-3 terms."""

    a1: float  # out-of-plane libration frequency [rad/s]
    open_loop: np.ndarray  # B of eq. (6): 4x4 xi-block of L0 under constant tension
    q_xi: np.ndarray  # 4x3: coefficients of phi^2, phi omega_phi, omega_phi^2 in xi'
    coupling_x: np.ndarray  # 4: coefficient of phi xi_j in omega_phi'
    coupling_y: np.ndarray  # 4: coefficient of omega_phi xi_j in omega_phi'


def expand(system: TetherSystem) -> Expansion:
    """Taylor-expand the model and check the structure the method relies on.

    Raises RuntimeError if the out-of-plane and in-plane blocks are not decoupled at first
    order or the out-of-plane block is not a centre, since the law would then not apply.
    """
    _, J, H = taylor2(system)
    scale = np.max(np.abs(J))
    z, xi = [PHI, OMEGA_PHI], list(XI)
    if np.max(np.abs(J[np.ix_(z, xi)])) > STRUCTURE_RTOL * scale \
            or np.max(np.abs(J[np.ix_(xi, z)])) > STRUCTURE_RTOL * scale:
        raise RuntimeError('the linearisation does not decouple phi from the in-plane motion')
    a1_sq = -J[OMEGA_PHI, PHI]
    if a1_sq <= 0.0 or abs(J[PHI, OMEGA_PHI] - 1.0) > STRUCTURE_RTOL \
            or abs(J[PHI, PHI]) + abs(J[OMEGA_PHI, OMEGA_PHI]) > STRUCTURE_RTOL * scale:
        raise RuntimeError(f'the out-of-plane block is not a centre (a1^2 = {a1_sq!r})')
    hz = H[OMEGA_PHI]
    if np.max(np.abs(hz[np.ix_(z, z)])) > STRUCTURE_RTOL * np.max(np.abs(hz)):
        raise RuntimeError('omega_phi\' has terms even in (phi, omega_phi): the reduced '
                           'dynamics is not odd, so eq. (18) does not give its stability')
    q_xi = np.array([[0.5 * H[i, PHI, PHI], H[i, PHI, OMEGA_PHI], 0.5 * H[i, OMEGA_PHI, OMEGA_PHI]]
                     for i in XI])
    return Expansion(a1=math.sqrt(a1_sq), open_loop=J[np.ix_(xi, xi)], q_xi=q_xi,
                     coupling_x=hz[PHI, xi].copy(), coupling_y=hz[OMEGA_PHI, xi].copy())


def place_poles(open_loop: np.ndarray, poles_rad_s: np.ndarray) -> np.ndarray:
    """K (1x4) with eig(open_loop - e4 K) = poles, by Ackermann's formula (single input)."""
    n = open_loop.shape[0]
    b = np.zeros(n)
    b[-1] = 1.0
    ctrb = np.column_stack([np.linalg.matrix_power(open_loop, k) @ b for k in range(n)])
    if np.linalg.cond(ctrb) > 1e14:
        raise RuntimeError('the in-plane motion is not controllable by the tension')
    coeffs = np.real(np.poly(poles_rad_s))
    phi_a = sum(c * np.linalg.matrix_power(open_loop, n - k) for k, c in enumerate(coeffs))
    return np.linalg.solve(ctrb.T, np.eye(n)[-1]) @ phi_a


def routh_hurwitz(a_minus: np.ndarray) -> dict[str, float]:
    """The conditions of eq. (9) for s^4 + c1 s^3 + c2 s^2 + c3 s + c4; all must be > 0.

    c1 = K4 and (c2, c3, c4) = the paper's (b1, b2, b3) when A^- has the form of eq. (8).
    """
    _, c1, c2, c3, c4 = np.real(np.poly(a_minus))
    return {'c1': c1, 'c2': c2, 'c3': c3, 'c4': c4,
            'c1 c2 c3 - c3^2 - c1^2 c4': c1 * c2 * c3 - c3 ** 2 - c1 ** 2 * c4}


def lie_matrix(a1: float) -> np.ndarray:
    """D with d/dt (c . m(z)) = (D c) . m(z) along z' = A0 z, m = (x^2, x y, y^2)."""
    a1_sq = a1 * a1
    return np.array([[0.0, -a1_sq, 0.0],
                     [2.0, 0.0, -2.0 * a1_sq],
                     [0.0, 1.0, 0.0]])


def equilibrate(a: np.ndarray, sweeps: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ruiz scaling: diag(rows) a diag(cols) with rows and columns of unit max-norm.

    The invariance equations mix units (a1^2 ~ 1e-6 s^-2 beside 1), which would make an
    unscaled solve lose most of its digits.
    """
    rows, cols = np.ones(a.shape[0]), np.ones(a.shape[1])
    for _ in range(sweeps):
        b = rows[:, None] * a * cols
        r = np.sqrt(np.max(np.abs(b), axis=1))
        c = np.sqrt(np.max(np.abs(b), axis=0))
        rows /= np.where(r > 0.0, r, 1.0)
        cols /= np.where(c > 0.0, c, 1.0)
    return rows[:, None] * a * cols, rows, cols


def solve_manifold(exp: Expansion, a_minus: np.ndarray, law: str,
                   free: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(eta 4x3, u~ 3) solving the second-order invariance equation (22).

    ``law`` 'centre_manifold' or 'scheduled' fixes (eta_1^11, eta_1^02, eta_3^02) = ``free``;
    'linear' or 'rupp' fixes u~ = 0, which leaves the manifold of the linear law alone.
    """
    D = lie_matrix(exp.a1)
    e4 = np.eye(4)[3][:, None]
    invariance = np.hstack([np.kron(np.eye(4), D) - np.kron(a_minus, np.eye(3)),
                            -np.kron(e4, np.eye(3))])
    rhs = exp.q_xi.reshape(-1)
    constraints = np.zeros((3, 15))
    if law in MANIFOLD_LAWS:
        for row, (i, k) in enumerate(FREE_ETA):
            constraints[row, 3 * i + k] = 1.0
        targets = np.asarray(free, dtype=float)
    else:
        constraints[:, 12:] = np.eye(3)
        targets = np.zeros(3)
    system = np.vstack([invariance, constraints])
    scaled, rows, cols = equilibrate(system)
    if np.linalg.cond(scaled) > 1e12:
        raise RuntimeError('the centre-manifold equations (23) are singular for this '
                           'configuration: the free parameters do not determine the manifold')
    w = cols * np.linalg.solve(scaled, rows * np.concatenate([rhs, targets]))
    return w[:12].reshape(4, 3), w[12:]


def reduced_cubic(exp: Expansion, eta: np.ndarray) -> dict[str, float]:
    """Coefficients c21 and c03 of omega_phi' on the manifold (those that set lambda)."""
    cx, cy = exp.coupling_x, exp.coupling_y
    return {'c21': float(cx @ eta[:, 1] + cy @ eta[:, 0]), 'c03': float(cy @ eta[:, 2])}


def lambda_of(exp: Expansion, eta: np.ndarray) -> float:
    """lambda of eq. (18), in the normalisation of eq. (11)."""
    c = reduced_cubic(exp, eta)
    a21 = c['c21'] / exp.a1 ** 3
    a03 = c['c03'] / exp.a1
    return 0.25 * (a21 + 3.0 * a03)


def decay_per_orbit(lam: float, a1: float, orbit_rate: float) -> float:
    """Predicted growth of 1/A^2 per orbit [rad^-2] for lambda (positive = decay)."""
    return -lam * a1 ** 3 * 2.0 * math.pi / orbit_rate


SIDES = ('pull', 'slack')  # -T above the nominal (towards tension_max), below (tension_min)


def swing_form(u: Sequence[float], a1: float) -> tuple[float, float]:
    """(P, S) with max and min of u~ over one libration of amplitude 1 at P +- S.

    On the linear libration z = A (cos s, -a1 sin s), u~ = A^2 (alpha cos^2 s + beta cos s
    sin s + gamma sin^2 s) with (alpha, beta, gamma) = (u20, -a1 u11, a1^2 u02), whose
    extremes over s are P +- S, P = (alpha + gamma) / 2, S = |((alpha - gamma) / 2, beta / 2)|.
    """
    alpha, beta, gamma = u[0], -a1 * u[1], a1 * a1 * u[2]
    return 0.5 * (alpha + gamma), math.hypot(0.5 * (alpha - gamma), 0.5 * beta)


@dataclass(frozen=True)
class Schedule:
    """n_bar(A) of law ``scheduled``: the largest |n_bar| whose quadratic swing fits the band.

    u~ = u_at_0 + n_bar u_per_n_bar (affine: eqs. 23-24 are linear in the free parameters).
    u~ > 0 slackens the tether (-T = m (u + K xi - u~)), so at amplitude A the slack swing
    is m A^2 max_s q(s) and the pull swing m A^2 max_s (-q(s)), q as in :func:`swing_form`;
    both are convex in nu = |n_bar|, so each bound m A^2 g(nu) <= swing_limit holds on an
    interval of nu whose upper end solves a quadratic (``_nu_limit``). The schedule is
    n_bar = sign * clip(min over the sides of that end, 0, n_bar_max): n_bar_max below the
    knee amplitude, ~1/A^2 above it, 0 above the fallback amplitude where even n_bar = 0
    swings too far. Pure float arithmetic: deterministic, replayable bit for bit.
    """

    a1: float  # [rad/s]
    mass: float  # [kg]
    fraction: float  # schedule_fraction
    n_bar_max: float  # bound on |n_bar| [s^2/rad]
    sign: float  # +1.0 or -1.0: the sign of n_bar that makes lambda < 0
    u_at_0: tuple[float, float, float]  # u~ coefficients at n_bar = 0 [m/s^2 per monomial]
    u_per_n_bar: tuple[float, float, float]  # their change per unit n_bar
    swing_limits: tuple[float, float]  # (pull, slack): fraction x band either side [N]
    lambda_per_n_bar: float  # d lambda / d n_bar [s^2 per s^2/rad]

    def __post_init__(self) -> None:
        a1 = self.a1
        du = tuple(self.sign * c for c in self.u_per_n_bar)  # along nu = |n_bar|
        alpha, beta, gamma = self.u_at_0[0], -a1 * self.u_at_0[1], a1 * a1 * self.u_at_0[2]
        dalpha, dbeta, dgamma = du[0], -a1 * du[1], a1 * a1 * du[2]
        p0, q0, r0 = 0.5 * (alpha + gamma), 0.5 * (alpha - gamma), 0.5 * beta
        p1, q1, r1 = 0.5 * (dalpha + dgamma), 0.5 * (dalpha - dgamma), 0.5 * dbeta
        qa = q1 * q1 + r1 * r1 - p1 * p1
        if not qa > 1e-12 * (q1 * q1 + r1 * r1):
            raise ConfigError('law scheduled: the n_bar part of u~ does not change sign over '
                              'a libration, so its swing cannot be bounded on both sides '
                              f'(u_per_n_bar = {list(self.u_per_n_bar)!r})')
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
        """(pull, slack) max of -u~ and u~ over a libration, per A^2 [m/s^2 / rad^2]."""
        u = tuple(c0 + n_bar * c1 for c0, c1 in zip(self.u_at_0, self.u_per_n_bar))
        p, s = swing_form(u, self.a1)
        return -p + s, p + s

    def swing(self, n_bar: float, amplitude: float) -> tuple[float, float]:
        """(pull, slack) quadratic tension swing m A^2 max(-+u~) [N] at amplitude A [rad]."""
        return tuple(self.mass * amplitude ** 2 * g for g in self.swing_per_a2(n_bar))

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

    def n_bar_array(self, a2: np.ndarray) -> np.ndarray:
        """:meth:`n_bar` on an array of A^2."""
        g_p, y_p, g_s, y_s = self._fast
        nu = np.full(a2.shape, self.n_bar_max)
        slow = ~((a2 * g_p <= y_p) & (a2 * g_s <= y_s))
        if slow.any():
            a = a2[slow]
            pull, slack = self._sides
            nu[slow] = np.maximum(0.0, np.minimum(np.minimum(
                self.n_bar_max, self._nu_limit_array(pull, a)), self._nu_limit_array(slack, a)))
        return self.sign * nu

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
        }


@dataclass(frozen=True)
class TensionLaw:
    """A derived law, ready to evaluate: T = m (-u - K xi + u~(phi, omega_phi)).

    For law scheduled, u~ uses n_bar = ``schedule.n_bar(A^2)``; ``n_bar``, ``eta``,
    ``quadratic``, ``lam`` and ``predicted_decay_per_orbit`` are then those of the
    small-amplitude limit n_bar = +-n_bar_max (below the knee amplitude).
    """

    config: ControllerConfig
    a1: float  # [rad/s]
    gains: tuple[float, float, float, float]  # K1..K4 of eq. (7)
    a_minus: np.ndarray = field(repr=False)  # eq. (8)
    eigenvalues: np.ndarray = field(repr=False)  # of A^- [rad/s]
    routh: dict = field(repr=False)
    n_bar: float  # used value (solved when decay_per_orbit was given)
    eta: np.ndarray = field(repr=False)  # 4x3 manifold coefficients, rows xi_1..xi_4
    quadratic: tuple[float, float, float]  # (u20, u11, u02) [m/s^2 per monomial]
    lam: float  # lambda of eq. (18) [s^2]
    predicted_decay_per_orbit: float  # [rad^-2 / orbit]
    schedule: Optional[Schedule] = None  # law scheduled only

    @property
    def system(self) -> TetherSystem:
        return self.config.system

    @property
    def limits(self) -> TensionLimits:
        return self.config.limits

    def tension(self, x) -> float:
        """Unclamped tension T [N] for the full state ``x`` (absolute theta and l)."""
        return self._evaluate(x)

    def command(self, x) -> tuple[float, bool]:
        """(T clamped to the limits [N], whether it was clamped); raises on non-finite T."""
        return self.limits.clamp(self._evaluate(x))

    def tension_array(self, x) -> np.ndarray:
        """:meth:`tension` on arrays: ``x`` holds six arrays of equal shape (n,)."""
        return LawBank((self,), np.zeros(np.shape(x[0]), dtype=np.intp)).tension(x)

    def command_array(self, x) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`command` on arrays; a non-finite tension stays NaN instead of raising."""
        return LawBank((self,), np.zeros(np.shape(x[0]), dtype=np.intp)).command(x)

    def nominal_tension(self) -> float:
        """T = -m u [N], the fail-safe that holds the equilibrium."""
        return -self.system.nominal_tension_magnitude()

    def __post_init__(self) -> None:
        sys_ = self.config.system
        theta_eq = float(sys_.equilibrium_state()[THETA])
        head = (sys_.subsatellite_mass, sys_.nominal_acceleration(), theta_eq,
                sys_.nominal_length) + tuple(self.gains)
        if self.schedule is None:
            object.__setattr__(self, '_consts', head + tuple(self.quadratic))
        else:
            object.__setattr__(self, '_consts', head + self.schedule.u_at_0
                               + self.schedule.u_per_n_bar + (1.0 / self.a1,))

    def _evaluate(self, x) -> float:
        if self.schedule is not None:
            return self._evaluate_scheduled(x)
        m, u, theta_eq, ls, k1, k2, k3, k4, u20, u11, u02 = self._consts
        phi, wphi, th, wth, ln, v = x
        dth = math.remainder(th - theta_eq, 2.0 * math.pi)
        return m * (-u - k1 * dth - k2 * wth - k3 * (ln - ls) - k4 * v
                    + u20 * phi * phi + u11 * phi * wphi + u02 * wphi * wphi)

    def _evaluate_scheduled(self, x) -> float:
        """As :meth:`_evaluate` with u~ coefficients u_at_0 + n_bar(A^2) u_per_n_bar."""
        m, u, theta_eq, ls, k1, k2, k3, k4, c20, c11, c02, d20, d11, d02, inv_a1 = self._consts
        phi, wphi, th, wth, ln, v = x
        r = wphi * inv_a1
        n = self.schedule.n_bar(phi * phi + r * r)
        dth = math.remainder(th - theta_eq, 2.0 * math.pi)
        return m * (-u - k1 * dth - k2 * wth - k3 * (ln - ls) - k4 * v
                    + (c20 + n * d20) * phi * phi + (c11 + n * d11) * phi * wphi
                    + (c02 + n * d02) * wphi * wphi)

    def summary(self) -> dict:
        """Plain-data description (JSON keys are stable; see the README)."""
        sys_ = self.system
        return {
            'law': self.config.law,
            'equilibrium': sys_.equilibrium,
            'a1': self.a1,
            'orbit_rate': sys_.orbit_rate,
            'nominal_tension_N': self.nominal_tension(),
            'k': list(self.gains),
            'a_minus_eigenvalues': [[float(e.real), float(e.imag)] for e in self.eigenvalues],
            'a_minus_eigenvalues_per_omega': [[float(e.real / sys_.orbit_rate),
                                               float(e.imag / sys_.orbit_rate)]
                                              for e in self.eigenvalues],
            'routh_hurwitz': {k: float(v) for k, v in self.routh.items()},
            'm_bar': self.config.m_bar,
            'n_bar': self.n_bar,
            'p_bar': self.config.p_bar,
            'eta': {f'xi{i + 1}': dict(zip(MONOMIALS, map(float, row)))
                    for i, row in enumerate(self.eta)},
            'u20': self.quadratic[0], 'u11': self.quadratic[1], 'u02': self.quadratic[2],
            'lambda': self.lam,
            'predicted_decay_per_orbit': self.predicted_decay_per_orbit,
            'tension_band_N': [self.limits.tension_min, self.limits.tension_max],
        } | ({} if self.schedule is None else self.schedule.summary(sys_.orbit_rate))


def remainder_array(x: np.ndarray, y: float) -> np.ndarray:
    """math.remainder(x, y) on an array, exactly (fmod is exact, and so is the +-y shift by
    Sterbenz's lemma); an exact tie |x| = (k + 1/2) y may differ in sign from it."""
    r = np.fmod(x, y)
    half = 0.5 * y
    return np.where(r > half, r - y, np.where(r < -half, r + y, r))


class LawBank:
    """Tensions of many trajectories at once, trajectory i under ``laws[which[i]]``.

    Mirrors :meth:`TensionLaw._evaluate` operation for operation (IEEE arithmetic gives the
    same bits elementwise; remainder by :func:`remainder_array`), so a batch run follows
    the scalar one. All laws must share the system and the tension limits.
    """

    def __init__(self, laws: Sequence[TensionLaw], which: np.ndarray) -> None:
        self.laws = tuple(laws)
        self.which = np.asarray(which, dtype=np.intp)
        if not self.laws:
            raise ConfigError('LawBank needs at least one law')
        first = self.laws[0]
        for law in self.laws[1:]:
            if law.system != first.system or law.limits != first.limits:
                raise ConfigError('LawBank: the laws must share the system and tension limits')
        if self.which.size and not 0 <= self.which.min() <= self.which.max() < len(laws):
            raise ConfigError(f'LawBank: law index out of range 0..{len(laws) - 1}')
        self.head = first._consts[:4]  # m, u, theta_eq, l*: the system's
        table = np.array([law._consts[4:11] + (law._consts[11:14] if law.schedule
                                               else (0.0, 0.0, 0.0)) for law in self.laws])
        self.columns = tuple(table[self.which].T)  # k1..k4, c20, c11, c02, d20, d11, d02
        self.scheduled = tuple((law.schedule, np.flatnonzero(self.which == j))
                               for j, law in enumerate(self.laws) if law.schedule is not None)
        self.inv_a1 = 1.0 / first.a1
        self.limits = first.limits

    def take(self, keep: np.ndarray) -> 'LawBank':
        """The bank for the trajectories ``keep`` (indices or a mask), in that order."""
        return LawBank(self.laws, self.which[keep])

    def tension(self, x) -> np.ndarray:
        """Unclamped T [N] for six state arrays (absolute theta and l)."""
        m, u, theta_eq, ls = self.head
        k1, k2, k3, k4, u20, u11, u02, d20, d11, d02 = self.columns
        phi, wphi, th, wth, ln, v = x
        if self.scheduled:
            u20, u11, u02 = u20.copy(), u11.copy(), u02.copy()
            for schedule, rows in self.scheduled:
                r = wphi[rows] * self.inv_a1
                n = schedule.n_bar_array(phi[rows] * phi[rows] + r * r)
                u20[rows] = u20[rows] + n * d20[rows]
                u11[rows] = u11[rows] + n * d11[rows]
                u02[rows] = u02[rows] + n * d02[rows]
        dth = remainder_array(th - theta_eq, 2.0 * math.pi)
        return m * (-u - k1 * dth - k2 * wth - k3 * (ln - ls) - k4 * v
                    + u20 * phi * phi + u11 * phi * wphi + u02 * wphi * wphi)

    def command(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(T clamped to the limits [N], clamped mask), as TensionLimits.clamp elementwise;
        a non-finite T stays NaN (the scalar command raises): the caller masks it."""
        t = self.tension(x)
        lo, hi = -self.limits.tension_max, -self.limits.tension_min
        with np.errstate(invalid='ignore'):
            clamped = (t < lo) | (t > hi)
        return np.where(np.isfinite(t), np.clip(t, lo, hi), np.nan), clamped


def linear_gains(config: ControllerConfig, exp: Expansion) -> tuple[float, float, float, float]:
    """K1..K4: given, placed, or Rupp's (0, 0, a Omega^2, b Omega)."""
    if config.law == 'rupp':
        a, b = config.rupp
        omega = config.system.orbit_rate
        return (0.0, 0.0, float(a * omega * omega), float(b * omega))
    if config.gains is not None:
        return tuple(float(k) for k in config.gains)
    poles = np.asarray(config.poles, dtype=float) * config.system.orbit_rate
    return tuple(float(k) for k in place_poles(exp.open_loop, poles))


def closed_loop(exp: Expansion, gains) -> np.ndarray:
    """A^- = B - e4 K, eq. (8)."""
    a_minus = exp.open_loop.copy()
    a_minus[3] -= np.asarray(gains)
    return a_minus


def check_hurwitz(a_minus: np.ndarray, gains, source: str = '') -> tuple[np.ndarray, dict]:
    """Eigenvalues and eq. (9); ValueError naming ``source`` (what set K) if not Hurwitz."""
    eig = np.linalg.eigvals(a_minus)
    routh = routh_hurwitz(a_minus)
    failed = [f'{name} = {value:.6g}' for name, value in routh.items() if not value > 0.0]
    k = ', '.join(f'K{i + 1} = {g:.6g}' for i, g in enumerate(gains))
    if source:
        k = f'{source} ({k})'
    if failed or np.max(eig.real) >= 0.0:
        raise ConfigError(f'A^- is not Hurwitz for {k}: Routh-Hurwitz (eq. 9) fails at '
                          f'{"; ".join(failed) or "none"}, eigenvalues '
                          + ', '.join(f'{e:.4g}' for e in eig))
    return eig, routh


def derive(config: ControllerConfig) -> TensionLaw:
    """Derive the law for ``config``; ValueError for a law that cannot work.

    Refused: A^- not Hurwitz (for rupp: its rupp_a, rupp_b); lambda >= 0 for the
    centre-manifold law (with the sign n_bar needs) and for the scheduled law at n_bar_max.
    The linear and rupp laws report their lambda without refusing: they are baselines.
    """
    sys_ = config.system
    exp = expand(sys_)
    gains = linear_gains(config, exp)
    a_minus = closed_loop(exp, gains)
    source = ('law rupp with rupp_a = {:.6g}, rupp_b = {:.6g}'.format(*config.rupp)
              if config.law == 'rupp' else '')
    eig, routh = check_hurwitz(a_minus, gains, source)
    m_bar, p_bar = config.m_bar, config.p_bar
    schedule = None

    def manifold(n_bar: float):
        eta, u = solve_manifold(exp, a_minus, config.law, (m_bar, n_bar, p_bar))
        return eta, u, lambda_of(exp, eta)

    if config.law not in MANIFOLD_LAWS:
        eta, u, lam = manifold(0.0)
        n_bar = float(eta[FREE_ETA[1]])
    elif config.law == 'scheduled':
        schedule = derive_schedule(config, exp.a1, manifold)
        n_bar = schedule.sign * schedule.n_bar_max
        eta, u, lam = manifold(n_bar)
    else:
        lam0 = manifold(0.0)[2]
        slope = manifold(1.0)[2] - lam0  # lambda is affine in n_bar (eqs. 24 and 28)
        if slope == 0.0:
            raise RuntimeError('lambda does not depend on n_bar for this plant')
        if config.target_decay is not None:
            lam_target = -config.target_decay * sys_.orbit_rate / (
                2.0 * math.pi * exp.a1 ** 3)
            n_bar = (lam_target - lam0) / slope
        else:
            n_bar = float(config.n_bar)
        eta, u, lam = manifold(n_bar)
        if not lam < 0.0:
            bound = -lam0 / slope
            side = '<' if slope > 0.0 else '>'
            raise ConfigError(f'lambda = {lam:.6g} >= 0 with n_bar = {n_bar:.6g}: phi would '
                              f'not decay; the centre-manifold law needs n_bar {side} '
                              f'{bound:.6g}')
    return TensionLaw(config=config, a1=exp.a1, gains=gains, a_minus=a_minus,
                      eigenvalues=eig, routh=routh, n_bar=n_bar, eta=eta,
                      quadratic=tuple(float(c) for c in u), lam=lam,
                      predicted_decay_per_orbit=decay_per_orbit(lam, exp.a1, sys_.orbit_rate),
                      schedule=schedule)


def derive_schedule(config: ControllerConfig, a1: float, manifold) -> Schedule:
    """The :class:`Schedule` of law scheduled; ``manifold(n_bar)`` -> (eta, u~, lambda).

    u~ and lambda are affine in n_bar (eqs. 23-24 are linear in the free parameters), so two
    solves give them for every n_bar. ValueError if lambda >= 0 at n_bar_max or the band has
    no room on one side of the nominal tension.
    """
    sys_, lim = config.system, config.limits
    fraction, n_bar_max = config.schedule
    _, u0, lam0 = manifold(0.0)
    _, u1, lam1 = manifold(n_bar_max)  # a step of n_bar's scale keeps the differences exact
    slope = (lam1 - lam0) / n_bar_max
    if slope == 0.0:
        raise RuntimeError('lambda does not depend on n_bar for this plant')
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
                    swing_limits=tuple(fraction * r for r in room), lambda_per_n_bar=slope)


__all__ = ['STATE_NAMES', 'MONOMIALS', 'TensionLaw', 'Schedule', 'LawBank', 'derive',
           'expand', 'solve_manifold', 'lambda_of', 'routh_hurwitz', 'place_poles',
           'decay_per_orbit', 'swing_form']
