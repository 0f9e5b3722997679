"""Law ``pump`` (beyond the paper): the tension pumps energy out of phi at twice the
libration frequency, phase-locked to (phi, omega_phi), on the linear law of eq. (7); the
linear law alone near the equilibrium.

Why the tension can drain phi (the mechanism of the time-optimal control of issue 14).
The out-of-plane motion is, to leading order in l*/r0 and in the amplitude (eq. (5) with
the corrected sign of its length-rate term),

    phi'' = -a1^2 phi - 2 (v / l) omega_phi,   a1 ~ 2 Omega  [rad/s].

With psi = l phi [m] (the out-of-plane offset of the subsatellite, the Liouville
variable of this equation) the length-rate term disappears:

    psi'' = -(a1^2 - v' / l) psi,   E = (psi'^2 + a1^2 psi^2) / 2,   dE/dt = (v' / l) psi psi',

and v' = T / m + N(x) (eq. (5): gravity gradient, centrifugal and Coriolis terms N): the
tension modulates the stiffness of psi directly. On the libration psi = A cos s,
psi' = -a1 A sin s (s ~ a1 t), psi psi' = -(a1 A^2 / 2) sin 2s: E falls when the tether is
pulled harder (T / m more negative) while sin 2s < 0 and slackened while sin 2s > 0: a
tension wave at 2 s, twice the libration frequency, at the band's limits when it is large:
the optimal's bang-bang with about 8 switches per orbit. Its rate is set by the tension
swing relative to m a1^2 l*, not by A: d(A^2)/dt ~ -A^2, an exponential decay, where the
centre-manifold law's quadratic u~ only gives d(A^2)/dt ~ -A^4 (the paper's algebraic one).

The feedback (memoryless: the replay recomputes every command from the recorded state).
The amplitude and phase come from psi, scaled by l*, with no trigonometry:

    x = l phi / l*,   y = (l omega_phi + v phi) / (a1 l*)   [rad],   A^2 = x^2 + y^2,
    cos 2s = (x^2 - y^2) / A^2,   sin 2s = -2 x y / A^2,

(l-corrected: phi, omega_phi alone misread the phase once l swings by tens of %). Then

    f = w F cos(2s - delta)   [m/s^2],   F = pump_gain * u   (u = -T* / m, eq. 6),
    T = m (-u - K(w) xi + f), clamped to the band,

where the phase delta (pump_phase) places the tension wave against the libration. The
greedy choice from dE/dt alone is delta = +90 deg (pull while sin 2s < 0); on the full
model the in-plane loop answers the forcing with a lag (l and theta through A^-, which
feed back into phi), and a seeded search against issue 14's bounds puts the fastest robust
approach to the terminal box at delta = 196 deg (-164 deg; README, law pump). With pump_gain
a few times the nominal tension the wave saturates: the command is bang-bang between the
band's limits, as the optimal one, and the in-plane loop K xi acts on the switching times.

The hand-over: w = clip((A^2 - A_off^2) / (A_on^2 - A_off^2), 0, 1) fades the pumping
between pump_on_amplitude A_on and pump_off_amplitude A_off, and the gains blend from the
pumping gains K_pump (closed_loop_poles) to the settling gains K_settle
(pump_settle_poles), K(w) = w K_pump + (1 - w) K_settle, so below A_off the law is the
linear law of eq. (7) with the settling poles, which brings the in-plane motion back to
station keeping (the issue's terminal box) while phi stays below A_off. The pumping also
fades with the in-plane swing, w -> w h, h = clip((GUARD_END - rho) / GUARD_WIDTH, 0, 1),

    rho = max(|(l~, v / w2)| / l*, |(theta~, omega_theta / w2)| 0.5 / 30 deg),  w2 = 2 a1,

the swing's amplitudes at the forcing frequency, scaled so that the path constraints
(|l~| <= 0.5 l*, |theta~| <= 30 deg) are rho = 0.5: when the swing grows towards them the
in-plane loop gets the whole band back (the radial motion is unstable without the
tension's feedback, and a saturated loop can lose the tether).

Units: phi [rad], omega_phi [rad/s], l, l~ [m], v [m/s], x, y, A [rad], F, f [m/s^2].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tether_rig.errors import SolverError

GUARD_END = 0.40  # in-plane swing rho where the pumping has faded out (path limits: 0.5)
GUARD_WIDTH = 0.24  # over which it fades: full pumping below rho = 0.16
THETA_LIMIT = math.pi / 6.0  # the path constraint |theta~| <= 30 deg, as rho = 0.5


@dataclass(frozen=True)
class Pump:
    """The pumping part of law pump: w(x) and f(x) (see the module docstring)."""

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
        forcing."""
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
    return Pump(l_star=config.system.nominal_length, inv_a1=1.0 / a1, inv_w=0.5 / a1,
                off2=off * off,
                inv_span=1.0 / (on * on - off * off), f_c=force * math.cos(phase),
                f_s=force * math.sin(phase), settle=tuple(float(k) for k in settle))
