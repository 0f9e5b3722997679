"""Law ``pump`` (beyond the paper, issue 14): a tension wave at twice the libration
frequency, phase-locked to psi = l phi, pumps energy out of phi on the linear law of eq. (7);
near the equilibrium the linear law alone. Mechanism, tuning and figures: README "Law pump"."""
from __future__ import annotations

import math
from dataclasses import dataclass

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
        return w, w / a2 * (self.f_c * (x * x - y * y) - self.f_s * (2.0 * x * y))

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
        f = w / safe * (self.f_c * (x * x - y * y) - self.f_s * (2.0 * x * y))
        return np.where(on, w, 0.0), np.where(on, f, 0.0)


def make_pump(config, a1: float, nominal_acceleration: float,
              settle: tuple[float, float, float, float]) -> Pump:
    """The :class:`Pump` of ``config`` (a ControllerConfig of law pump); ``settle`` are the
    gains K_settle placed at pump_settle_poles."""
    gain, phase, on, off = config.pump
    force = gain * nominal_acceleration
    with mpmath.workprec(200):  # cos and sin rounded once, not the machine's libm
        cos, sin = float(mpmath.cos(phase)), float(mpmath.sin(phase))
    return Pump(l_star=config.system.nominal_length, inv_a1=1.0 / a1, inv_w=0.5 / a1,
                off2=off * off,
                inv_span=1.0 / (on * on - off * off), f_c=force * cos,
                f_s=force * sin, settle=tuple(float(k) for k in settle))
