"""The derived law and its scalar evaluation: T = m (-u - K xi + u~(phi, omega_phi)).

:func:`derive` runs the steps of :mod:`tether_controller.law.derivation` (eqs. (6)-(9) for
the linear part, (20)-(24) for the manifold, (18) for lambda) and, for law scheduled,
:func:`tether_controller.law.schedule.derive_schedule`; it returns a :class:`TensionLaw`.
The numbers the tension reads are one named record, :class:`Coefficients`, shared with
:class:`tether_controller.law.bank.LawBank` so both evaluate the same expression.

The linear part is eq. (7); the quadratic feedback enters the tension as m u~ (u~ is an
acceleration; the paper's printed final law drops the m). Law scheduled replaces u~'s
coefficients by u_at_0 + n_bar(A^2) u_per_n_bar (:class:`Schedule`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Optional

import numpy as np

from tether_controller.law.bank import LawBank
from tether_controller.law.derivation import (FREE_ETA, MONOMIALS, check_hurwitz, closed_loop,
                                              decay_per_orbit, expand, lambda_of, linear_gains,
                                              n_bar_for_decay, place_poles, solve_manifold)
from tether_controller.law.pump import Pump, make_pump
from tether_controller.law.schedule import Schedule, derive_schedule
from tether_controller.params import MANIFOLD_LAWS, ControllerConfig
from tether_rig.errors import ConfigError, SolverError
from tether_sim.model import THETA, TetherSystem
from tether_sim.params import TensionLimits

TWO_PI = 2.0 * math.pi  # theta~ is theta - theta_eq wrapped to [-pi, pi]


@dataclass(frozen=True, slots=True)
class Coefficients:
    """What T(x) reads: T = m (-u - K1 theta~ - K2 omega_theta - K3 l~ - K4 v
    + (u20 + n du20) phi^2 + (u11 + n du11) phi omega_phi + (u02 + n du02) omega_phi^2),
    n = n_bar(A^2) for law scheduled and du = 0 for the others (which ignore n).

    Units: phi [rad], omega_phi [rad/s]; u~ = u20 phi^2 + ... is an acceleration [m/s^2].
    """

    m: float  # subsatellite mass [kg]
    u: float  # nominal acceleration: T* = -m u [m/s^2]
    theta_eq: float  # in-plane angle of the equilibrium [rad]; theta~ = theta - theta_eq
    l_star: float  # nominal tether length l* [m]; l~ = l - l*
    k1: float  # K1 of eq. (7), on theta~ [1/s^2]
    k2: float  # K2, on omega_theta [1/s]
    k3: float  # K3, on l~ [1/s^2]
    k4: float  # K4, on v [1/s]
    u20: float  # u~ per phi^2 [m/s^2 / rad^2] (law scheduled: at n_bar = 0)
    u11: float  # u~ per phi omega_phi [m/s / rad^2]
    u02: float  # u~ per omega_phi^2 [m / rad^2]
    du20: float  # d u20 / d n_bar [u20's unit per s^2/rad]; 0 unless law scheduled
    du11: float  # d u11 / d n_bar
    du02: float  # d u02 / d n_bar
    inv_a1: float  # 1 / a1 [s/rad]: A^2 = phi^2 + (omega_phi / a1)^2

    def __post_init__(self) -> None:
        for f in fields(self):
            if not math.isfinite(getattr(self, f.name)):
                raise SolverError(f'the derived law has a non-finite coefficient: '
                                  f'{f.name} = {getattr(self, f.name)!r}')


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
    pump: Optional[Pump] = None  # law pump only: T = m (-u - K xi + f(phi, omega_phi))
    coefficients: Coefficients = field(init=False, repr=False, compare=False)  # what T reads

    def __post_init__(self) -> None:
        sys_ = self.config.system
        k1, k2, k3, k4 = self.gains
        if self.schedule is None:
            (u20, u11, u02), (du20, du11, du02) = self.quadratic, (0.0, 0.0, 0.0)
        else:
            (u20, u11, u02), (du20, du11, du02) = (self.schedule.u_at_0,
                                                   self.schedule.u_per_n_bar)
        object.__setattr__(self, 'coefficients', Coefficients(
            m=sys_.subsatellite_mass, u=sys_.nominal_acceleration(),
            theta_eq=float(sys_.equilibrium_state()[THETA]), l_star=sys_.nominal_length,
            k1=k1, k2=k2, k3=k3, k4=k4, u20=u20, u11=u11, u02=u02,
            du20=du20, du11=du11, du02=du02, inv_a1=1.0 / self.a1))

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

    def _evaluate(self, x) -> float:
        if self.schedule is not None:
            return self._evaluate_scheduled(x)
        if self.pump is not None:
            return self._evaluate_pump(x)
        c = self.coefficients
        phi, wphi, th, wth, ln, v = x
        dth = math.remainder(th - c.theta_eq, TWO_PI)
        return c.m * (-c.u - c.k1 * dth - c.k2 * wth - c.k3 * (ln - c.l_star) - c.k4 * v
                      + c.u20 * phi * phi + c.u11 * phi * wphi + c.u02 * wphi * wphi)

    def _evaluate_scheduled(self, x) -> float:
        """As :meth:`_evaluate` with u~ coefficients u_at_0 + n_bar(A^2) u_per_n_bar."""
        c = self.coefficients
        phi, wphi, th, wth, ln, v = x
        r = wphi * c.inv_a1
        n = self.schedule.n_bar(phi * phi + r * r)
        dth = math.remainder(th - c.theta_eq, TWO_PI)
        return c.m * (-c.u - c.k1 * dth - c.k2 * wth - c.k3 * (ln - c.l_star) - c.k4 * v
                      + (c.u20 + n * c.du20) * phi * phi + (c.u11 + n * c.du11) * phi * wphi
                      + (c.u02 + n * c.du02) * wphi * wphi)

    def _evaluate_pump(self, x) -> float:
        """T = m (-u - K(w) xi + f), K(w) = w K + (1 - w) K_settle (law pump, u~ = 0)."""
        c = self.coefficients
        phi, wphi, th, wth, ln, v = x
        dth = math.remainder(th - c.theta_eq, TWO_PI)
        w, f = self.pump.terms(phi, wphi, dth, wth, ln, v)
        s1, s2, s3, s4 = self.pump.settle
        r = 1.0 - w
        return c.m * (-c.u - (w * c.k1 + r * s1) * dth - (w * c.k2 + r * s2) * wth
                      - (w * c.k3 + r * s3) * (ln - c.l_star) - (w * c.k4 + r * s4) * v + f)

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
        } | ({} if self.schedule is None else self.schedule.summary(sys_.orbit_rate)) | (
            {} if self.pump is None else pump_summary(self.config, self.pump))


def pump_summary(config: ControllerConfig, pump: Pump) -> dict:
    """The keys law pump adds to :meth:`TensionLaw.summary` (shape pulse: no gain and no
    wave amplitude, its threshold on cos(2s - delta) instead)."""
    gain, phase, on, off = config.pump
    out = {'pump_shape': config.pump_shape or 'sine', 'pump_phase': phase,
           'pump_on_amplitude': on, 'pump_off_amplitude': off,
           'pump_settle_poles': list(config.settle_poles), 'pump_settle_k': list(pump.settle)}
    if pump.pulse is not None:
        return out | {'pump_pulse_threshold': pump.pulse[0]}
    wave = config.system.subsatellite_mass * math.hypot(pump.f_c, pump.f_s)
    return out | {'pump_gain': gain, 'pump_wave_amplitude_N': wave}


def derive(config: ControllerConfig) -> TensionLaw:
    """Derive the law for ``config``; ConfigError for a law that cannot work.

    Refused: A^- not Hurwitz (for rupp: its rupp_a, rupp_b); lambda >= 0 for the
    centre-manifold law (with the sign n_bar needs) and for the scheduled law at n_bar_max.
    The linear and rupp laws report their lambda without refusing: they are baselines. Law
    pump is the linear law (its lambda, u~ = 0) plus :class:`~tether_controller.law.pump.Pump`.
    """
    sys_ = config.system
    exp = expand(sys_)
    gains = linear_gains(config, exp)
    a_minus = closed_loop(exp, gains)
    source = ('law rupp with rupp_a = {:.6g}, rupp_b = {:.6g}'.format(*config.rupp)
              if config.law == 'rupp' else '')
    eig, routh = check_hurwitz(a_minus, gains, source)
    m_bar, p_bar = config.m_bar, config.p_bar
    schedule = pump = None

    def manifold(n_bar: float) -> tuple[np.ndarray, np.ndarray, float]:
        eta, u = solve_manifold(exp, a_minus, config.law, (m_bar, n_bar, p_bar))
        return eta, u, lambda_of(exp, eta)

    if config.law not in MANIFOLD_LAWS:
        eta, u, lam = manifold(0.0)
        n_bar = float(eta[FREE_ETA[1]])
        if config.law == 'pump':
            settle = place_poles(exp.open_loop, np.asarray(config.settle_poles, dtype=float)
                                 * sys_.orbit_rate)
            check_hurwitz(closed_loop(exp, settle), settle, 'pump_settle_poles')
            pump = make_pump(config, exp.a1, sys_.nominal_acceleration(), tuple(settle))
    elif config.law == 'scheduled':
        schedule = derive_schedule(config, exp.a1, gains, manifold)
        n_bar = schedule.sign * schedule.n_bar_max
        eta, u, lam = manifold(n_bar)
    else:
        lam0 = manifold(0.0)[2]
        slope = manifold(1.0)[2] - lam0  # lambda is affine in n_bar (eqs. 24 and 28)
        if slope == 0.0:
            raise SolverError('lambda does not depend on n_bar for this plant')
        decay = config.target_decay_per_orbit
        n_bar = float(config.n_bar) if decay is None else n_bar_for_decay(
            decay, lam0, slope, exp.a1, sys_.orbit_rate)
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
                      schedule=schedule, pump=pump)
