"""Law ``pump`` (beyond the paper, issue 14): a tension wave at twice the libration
frequency, phase-locked to psi = l phi, pumps energy out of phi on the linear law of eq. (7);
near the equilibrium the linear law alone. Mechanism, tuning and figures: README "Law pump".

Two wave shapes (``pump_shape``): ``sine``, F cos(2s - delta) of a fixed amplitude F =
pump_gain T* (issue 14), and ``pulse`` (issue 26), the band-aware one: the tension at the
band's upper limit while cos(2s - delta) > c0 and at its lower limit otherwise, the duty
cycle arccos(c0) / pi = (T* - T_min) / (T_max - T_min) keeping the mean at T*, whatever
the band's shape around T*."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import mpmath
import numpy as np

from tether_rig.errors import SolverError

GUARD_END = 0.40  # in-plane swing rho where the pumping has faded out (path limits: 0.5)
GUARD_WIDTH = 0.24  # over which it fades: full pumping below rho = 0.16
THETA_LIMIT = math.pi / 6.0  # the path constraint |theta~| <= 30 deg, as rho = 0.5


@dataclass(frozen=True)
class Pump:
    """The pumping part of law pump: w(x) and f(x) (:meth:`terms`)."""

    l_star: float  # l* [m]
    inv_a1: float  # 1 / a1 [s/rad]
    inv_w: float  # 1 / (2 a1) [s/rad]: the swing's rates at the forcing frequency
    off2: float  # A_off^2 [rad^2]
    inv_span: float  # 1 / (A_on^2 - A_off^2) [rad^-2]
    f_c: float  # F cos(delta) [m/s^2]
    f_s: float  # F sin(delta) [m/s^2]
    settle: tuple[float, float, float, float]  # K_settle [1/s^2, 1/s, 1/s^2, 1/s]
    pulse: Optional[tuple[float, float, float]] = None  # shape pulse: (c0 [-], f at the
    # slack end, f at the pull end [m/s^2]; pulse_levels), F = 1 (f_c, f_s: cos, sin delta)

    def __post_init__(self) -> None:
        for name in ('l_star', 'inv_a1', 'inv_w', 'off2', 'inv_span', 'f_c', 'f_s'):
            if not math.isfinite(getattr(self, name)):
                raise SolverError(f'law pump: a non-finite coefficient {name} = '
                                  f'{getattr(self, name)!r}')

    def terms(self, phi: float, wphi: float, dth: float, wth: float, ln: float,
              v: float) -> tuple[float, float]:
        """(w, f [m/s^2]) at the state (dth = theta~ wrapped): the pumping weight and the
        forcing, memoryless (the replay recomputes every command from the recorded state).

        The phase comes from psi = l phi scaled by l*, with no trigonometry (the l-correction
        matters once l swings by tens of %): x = l phi / l*, y = (l omega_phi + v phi) /
        (a1 l*) [rad], A^2 = x^2 + y^2, cos 2s = (x^2 - y^2) / A^2, sin 2s = -2 x y / A^2,
        and f = w F cos(2s - delta) [m/s^2] (F = pump_gain u). The weight
        w = clip((A^2 - A_off^2) / (A_on^2 - A_off^2), 0, 1) clip((GUARD_END - rho) /
        GUARD_WIDTH, 0, 1) fades the pumping below A_on and as the in-plane swing
        rho = max(|(l~, v / w2)| / l*, |(theta~, omega_theta / w2)| 0.5 / 30 deg), w2 = 2 a1,
        nears the path constraints (rho = 0.5 there); the gains blend as
        K(w) = w K_pump + (1 - w) K_settle.
        """
        x = ln * phi / self.l_star
        y = (ln * wphi + v * phi) * self.inv_a1 / self.l_star
        a2 = x * x + y * y
        dl, rl, rt = (ln - self.l_star) / self.l_star, v * self.inv_w / self.l_star, \
            wth * self.inv_w
        rho = max(math.sqrt(dl * dl + rl * rl),
                  math.sqrt(dth * dth + rt * rt) * (0.5 / THETA_LIMIT))
        w = (max(0.0, min(1.0, (a2 - self.off2) * self.inv_span))
             * max(0.0, min(1.0, (GUARD_END - rho) / GUARD_WIDTH)))
        if not w > 0.0:
            return 0.0, 0.0
        wave = (self.f_c * (x * x - y * y) - self.f_s * (2.0 * x * y)) / a2
        if self.pulse is not None:
            c0, f_hi, f_lo = self.pulse
            return w, w * (f_hi if wave > c0 else f_lo)
        return w, w * wave

    def terms_array(self, phi: np.ndarray, wphi: np.ndarray, dth: np.ndarray,
                    wth: np.ndarray, ln: np.ndarray, v: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`terms` on arrays, operation for operation."""
        x = ln * phi / self.l_star
        y = (ln * wphi + v * phi) * self.inv_a1 / self.l_star
        a2 = x * x + y * y
        dl, rl, rt = (ln - self.l_star) / self.l_star, v * self.inv_w / self.l_star, \
            wth * self.inv_w
        rho = np.maximum(np.sqrt(dl * dl + rl * rl),
                         np.sqrt(dth * dth + rt * rt) * (0.5 / THETA_LIMIT))
        w = (np.maximum(0.0, np.minimum(1.0, (a2 - self.off2) * self.inv_span))
             * np.maximum(0.0, np.minimum(1.0, (GUARD_END - rho) / GUARD_WIDTH)))
        on = w > 0.0
        safe = np.where(on, a2, 1.0)
        wave = (self.f_c * (x * x - y * y) - self.f_s * (2.0 * x * y)) / safe
        if self.pulse is not None:
            c0, f_hi, f_lo = self.pulse
            wave = np.where(wave > c0, f_hi, f_lo)
        f = w * wave
        return np.where(on, w, 0.0), np.where(on, f, 0.0)


def pulse_levels(config, nominal_acceleration: float) -> tuple[float, float, float]:
    """(c0, f_slack, f_pull) of shape pulse: the threshold on cos(2s - delta) above which
    the tension is at the band's slack end (-T = tension_min, the side where the sine's
    F cos(2s - delta) > 0 eases the pull) and below which at its pull end (tension_max),
    with the duty cycle arccos(c0) / pi = (tension_max - T*) / (tension_max - tension_min)
    that holds the mean at T*; f [m/s^2] puts T = m (-u + f) at each end (pump_gain < 1:
    that share of the room between T* and each end)."""
    lim, m = config.limits, config.system.subsatellite_mass
    share = 1.0 if config.pump_gain is None else config.pump_gain  # of the room each side
    nominal = -m * nominal_acceleration  # T* [N] (< 0: a pull)
    slack = (lim.tension_max + nominal) / (lim.tension_max - lim.tension_min)
    with mpmath.workprec(200):
        c0 = float(mpmath.cos(mpmath.pi * slack))
    return (c0, share * (-lim.tension_min - nominal) / m,
            share * (-lim.tension_max - nominal) / m)


def make_pump(config, a1: float, nominal_acceleration: float,
              settle: tuple[float, float, float, float]) -> Pump:
    """The :class:`Pump` of ``config`` (a ControllerConfig of law pump); ``settle`` are the
    gains K_settle placed at pump_settle_poles."""
    gain, phase, on, off = config.pump
    pulse = pulse_levels(config, nominal_acceleration) if config.pump_shape == 'pulse' \
        else None
    force = 1.0 if pulse is not None else gain * nominal_acceleration
    with mpmath.workprec(200):  # cos and sin rounded once, not the machine's libm
        cos, sin = float(mpmath.cos(phase)), float(mpmath.sin(phase))
    return Pump(l_star=config.system.nominal_length, inv_a1=1.0 / a1, inv_w=0.5 / a1,
                off2=off * off,
                inv_span=1.0 / (on * on - off * off), f_c=force * cos,
                f_s=force * sin, settle=tuple(float(k) for k in settle), pulse=pulse)
