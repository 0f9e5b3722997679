"""Law ``pump`` (beyond the paper): reel the tether at twice the libration frequency,
phase-locked to (phi, omega_phi), to pump energy out of phi; the linear law of eq. (7)
alone near the equilibrium.

Idea (the structure of the time-optimal control of issue 14). Near the equilibrium the
out-of-plane motion is, to leading order in l*/r0 and in the amplitude,

    phi'' = -a1^2 phi - 2 (v / l) omega_phi + (in-plane coupling),   a1 ~ 2 Omega,

(eq. (5) with the corrected sign of the length-rate term). With the energy
E = (omega_phi^2 + a1^2 phi^2) / 2 [rad^2/s^2], dE/dt = -2 (v / l) omega_phi^2 + ...: a
reel paying out (v > 0) while omega_phi^2 is large, at the crossings of phi = 0, and
hauling in (v < 0) at the turning points drains E. On the libration phi = A cos s,
omega_phi = -a1 A sin s (s = a1 t), omega_phi^2 = a1^2 A^2 (1 - cos 2s) / 2, so the length
must swing at 2 s: l~ = D l* cos(2 s - psi), v / l ~ -2 a1 D sin(2 s - psi). Averaged over
a libration, <sin(2s - psi) (1 - cos 2s)> = sin(psi) / 2, so

    dE/dt = a1^3 D sin(psi) A^2,   d(A^2)/dt = (2 / a1^2) dE/dt = 2 a1 D sin(psi) A^2,

fastest at psi = -90 deg: d(A^2)/dt = -2 a1 D A^2, that is A^2 falls by e^(8 pi D) per orbit
(a1 = 2 Omega). The decay is exponential at a rate set by the swing D (a fraction of l*),
not by A: the centre-manifold law's u~ ~ A^2 only gives d(A^2)/dt ~ A^4, the paper's
algebraic decay. On the full model (in-plane coupling, the band's clipping and the 5 s
hold) a scan of psi puts the fastest decay at -90 deg too, at about 2/3 of that rate
(README, law pump).

Feedback (memoryless, replayable bit for bit). The phase 2 s is read from the state with no
trigonometry: with r = omega_phi / a1 and A^2 = phi^2 + r^2,

    cos 2s = (phi^2 - r^2) / A^2,   sin 2s = -2 phi r / A^2.

The in-plane loop is the linear law of eq. (7), T = m (-u - K xi), with A^- = B - e4 K
Hurwitz. Added to it, an acceleration forcing f = Re(F e^{2 i s}) [m/s^2] drives the
closed loop at w = 2 a1; its steady response is xi = Re(G F e^{2 i s}) with
G = (i w I - A^-)^{-1} e4, so F = D l* e^{-i psi} / G_l (G_l: the l~ row of G [s^2]) makes
the length swing l~ = D l* cos(2 s - psi) exactly on the linearised loop. In the state,

    f = g(A) (F_c (phi^2 - r^2) + F_s phi r) / A^2,  F_c = Re F,  F_s = 2 Im F,
    g(A) = 1 - A_off^2 / A^2 for A > A_off, else 0,

so T = m (-u - K xi + f), clamped to the band. Where the band clips the forcing the
command is bang-bang between the band's limits, as the optimal one. The taper g hands
over to the linear law: the swing shrinks as A falls to the hand-over amplitude A_off and
is zero below it, where the in-plane loop settles on its own poles (the issue's terminal
box asks |l~| <= 0.02 l* at A <= 1 deg, so the swing must be gone by then).

Units: phi [rad], omega_phi [rad/s], r [rad], A [rad], F [m/s^2 per rad^0], f [m/s^2].
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from tether_controller.params import ControllerConfig
from tether_rig.errors import ConfigError

L_ROW = 2  # l~ in xi = (theta~, omega_theta, l~, v)


@dataclass(frozen=True)
class Pump:
    """The forcing f(phi, omega_phi) [m/s^2] of law pump, added to eq. (7)'s u + K xi."""

    swing: float  # D: length swing amplitude on the linearised loop, fraction of l* [-]
    phase: float  # psi: phase of l~ behind cos 2s [rad]
    off_amplitude: float  # A_off: below it the forcing is zero [rad]
    inv_a1: float  # 1 / a1 [s/rad]
    f_c: float  # Re F [m/s^2], on (phi^2 - r^2) / A^2
    f_s: float  # 2 Im F [m/s^2], on phi r / A^2

    def __post_init__(self) -> None:
        for name in ('f_c', 'f_s', 'inv_a1'):
            if not math.isfinite(getattr(self, name)):
                raise RuntimeError(f'law pump: the forcing has a non-finite coefficient '
                                   f'{name} = {getattr(self, name)!r}')

    @property
    def off2(self) -> float:
        """A_off^2 [rad^2]."""
        return self.off_amplitude * self.off_amplitude

    def forcing(self, phi: float, wphi: float) -> float:
        """f [m/s^2] at (phi [rad], omega_phi [rad/s]); 0 at A <= A_off."""
        r = wphi * self.inv_a1
        a2 = phi * phi + r * r
        off2 = self.off2
        if not a2 > off2:
            return 0.0
        return (a2 - off2) / (a2 * a2) * (self.f_c * (phi * phi - r * r) + self.f_s * (phi * r))

    def forcing_array(self, phi: np.ndarray, wphi: np.ndarray) -> np.ndarray:
        """:meth:`forcing` on arrays, operation for operation."""
        r = wphi * self.inv_a1
        a2 = phi * phi + r * r
        off2 = self.off2
        on = a2 > off2
        safe = np.where(on, a2, 1.0)
        f = (a2 - off2) / (safe * safe) * (self.f_c * (phi * phi - r * r) + self.f_s * (phi * r))
        return np.where(on, f, 0.0)

    def summary(self, nominal_length: float, mass: float) -> dict:
        """The pump's keys in :meth:`TensionLaw.summary`."""
        return {
            'pump_swing': self.swing,
            'pump_phase': self.phase,
            'pump_off_amplitude': self.off_amplitude,
            'pump_forcing_m_s2': [self.f_c, self.f_s],
            'pump_forcing_amplitude_N': mass * math.hypot(self.f_c, 0.5 * self.f_s),
            'pump_length_swing_m': self.swing * nominal_length,
        }


def derive_pump(config: ControllerConfig, a1: float, a_minus: np.ndarray) -> Pump:
    """The :class:`Pump` of law pump on the closed in-plane loop ``a_minus`` (A^-, eq. 8).

    ConfigError if the loop does not respond in length at 2 a1 (no forcing can swing l).
    """
    swing, phase, off = config.pump
    w = 2.0 * a1
    g = np.linalg.solve(1j * w * np.eye(4) - a_minus, np.eye(4)[3])[L_ROW]  # [s^2]
    if not abs(g) > 0.0:
        raise ConfigError('law pump: the closed in-plane loop has no length response at twice '
                          'the libration frequency, so no tension can swing the tether')
    f = swing * config.system.nominal_length * cmath.exp(-1j * phase) / complex(g)
    return Pump(swing=swing, phase=phase, off_amplitude=off, inv_a1=1.0 / a1,
                f_c=f.real, f_s=2.0 * f.imag)
