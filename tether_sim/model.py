"""Equations of motion of a tethered subsatellite in the main satellite's orbital frame.

Legend (Ji & Gao 1993, eq. 5; Liaw & Abed 1990):

========== =================== ==========================================================
symbol     name here           meaning
========== =================== ==========================================================
r0         orbit_radius        radius of the main satellite's circular orbit [m]
mu         gravitational_param gravitational parameter [m^3/s^2]
Omega      orbit_rate          sqrt(mu / r0^3) [rad/s]
m          subsatellite_mass   [kg]
l*         nominal_length      station-keeping tether length [m]
phi        STATE_NAMES[0]      out-of-plane angle [rad]
theta      STATE_NAMES[2]      in-plane angle from the local vertical [rad]
l, v       length, length_rate tether length [m] and its rate [m/s]
T          tension             force on the subsatellite along the tether [N]; T < 0 pulls
r_m        -                   subsatellite orbit radius, sqrt(r0^2 + l^2 + 2 r0 l cos th cos ph)
========== =================== ==========================================================

Derivation: the rotating frame has x radial (outward), y along-track, z along the orbit
normal, and turns at Omega about z; the main satellite sits at (r0, 0, 0). The subsatellite,
a point mass, is at l (cos phi cos theta, cos phi sin theta, sin phi). Per unit mass the
Lagrangian is L = |dR/dt + Omega x R|^2 / 2 + mu / |R| with R = (r0, 0, 0) + rho, and the
tension does work through l only (generalised force T/m). The mass matrix is
diag(l^2, l^2 cos^2 phi, 1). Checked against an inertial Cartesian model in
``test/unit/test_model_cartesian.py``.

Misprint in the printed eq. (5): the length-rate term of d(omega_phi)/dt is -2 v omega_phi / l
(a reel paying out slows the libration, as for theta); the paper prints +2 v omega_phi / l.
Its own Q0 term in eq. (6), -(2/l*) omega_phi v, has the right sign.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from tether_rig.checks import require_in
from tether_rig.errors import ConfigError
from tether_rig.names import (LENGTH, LENGTH_RATE, OMEGA_PHI, OMEGA_THETA, PHI,  # noqa: F401
                              STATE_NAMES, THETA)
from tether_sim import jet

EQUILIBRIA = ('outward', 'inward')  # x0 (theta = 0, above) and x~0 (theta = pi, below)
PHI_LIMIT = math.radians(85.0)  # the angles are singular at |phi| = 90 deg (1 / cos phi)
# Bounds of orbit_radius. The rig models an Earth orbit (the default mu is Earth's): both
# satellites must clear Earth's equatorial radius (WGS 84), whatever mu is given; and the
# orbit must stay inside Earth's Hill sphere (~1.5e6 km), beyond which the Sun, not Earth,
# is the central body. The upper bound also keeps r0^3 (orbit_rate) far from overflow.
EARTH_EQUATORIAL_RADIUS = 6_378_137.0  # [m]
MAX_ORBIT_RADIUS = 1.5e9  # [m]


@dataclass(frozen=True)
class TetherSystem:
    """Physical constants of the orbit and tether, validated on construction."""

    orbit_radius: float  # r0 [m]
    gravitational_parameter: float  # mu [m^3/s^2]
    subsatellite_mass: float  # m [kg]
    nominal_length: float  # l* [m]
    equilibrium: str = 'outward'  # 'outward' (x0) or 'inward' (x~0)

    def __post_init__(self) -> None:
        for name in ('orbit_radius', 'gravitational_parameter', 'subsatellite_mass',
                     'nominal_length'):
            require_in(name, getattr(self, name), 0.0)
        if self.nominal_length >= self.orbit_radius:
            raise ConfigError(f'nominal_length = {self.nominal_length!r}: must be < '
                              f'orbit_radius = {self.orbit_radius!r}')
        if self.equilibrium not in EQUILIBRIA:
            raise ConfigError(f'equilibrium = {self.equilibrium!r}: must be one of '
                              f'{", ".join(EQUILIBRIA)}')
        if self.orbit_radius > MAX_ORBIT_RADIUS:
            raise ConfigError(f'orbit_radius = {self.orbit_radius!r} m: must be <= '
                              f'{MAX_ORBIT_RADIUS:g} m (Earth\'s Hill sphere: beyond it Earth '
                              'is not the central body)')
        lowest = self.orbit_radius - (self.nominal_length if self.equilibrium == 'inward'
                                      else 0.0)
        if lowest <= EARTH_EQUATORIAL_RADIUS:
            what = ('orbit_radius - nominal_length (the inward subsatellite\'s radius)'
                    if self.equilibrium == 'inward' else 'orbit_radius')
            raise ConfigError(f'{what} = {lowest!r} m: must exceed Earth\'s equatorial radius '
                              f'{EARTH_EQUATORIAL_RADIUS:g} m (the rig models an Earth orbit)')

    @property
    def orbit_rate(self) -> float:
        """Omega = sqrt(mu / r0^3) [rad/s]."""
        r0 = self.orbit_radius
        return math.sqrt(self.gravitational_parameter / (r0 * r0 * r0))

    @property
    def orbit_period(self) -> float:
        """2 pi / Omega [s]."""
        return 2.0 * math.pi / self.orbit_rate

    def equilibrium_state(self) -> np.ndarray:
        """x0 = (0, 0, 0, 0, l*, 0) or x~0 = (0, 0, pi, 0, l*, 0)."""
        x = np.zeros(len(STATE_NAMES))
        x[THETA] = 0.0 if self.equilibrium == 'outward' else math.pi
        x[LENGTH] = self.nominal_length
        return x

    def nominal_acceleration(self) -> float:
        """u [m/s^2] such that T = -m u holds the equilibrium.

        outward: u = Omega^2 ((r0 + l*)^3 - r0^3) / (r0 + l*)^2, the paper's u (eq. 6);
        inward:  u = Omega^2 (r0^3 - (r0 - l*)^3) / (r0 - l*)^2, derived the same way.
        """
        r0, ls = self.orbit_radius, self.nominal_length
        rc = r0 + ls if self.equilibrium == 'outward' else r0 - ls
        omega = self.orbit_rate
        return omega * omega * abs(rc * rc * rc - r0 * r0 * r0) / (rc * rc)

    def nominal_tension_magnitude(self) -> float:
        """-T = m u [N] at the equilibrium."""
        return self.subsatellite_mass * self.nominal_acceleration()


PHYSICS = ('subsatellite_mass', 'nominal_length', 'gravitational_parameter', 'orbit_radius')


def model_error(truth: TetherSystem, model: TetherSystem) -> dict[str, float]:
    """The relative error truth / model - 1 of each ``PHYSICS`` constant that differs
    between the plant's truth and the controller's model (empty: none). A split equilibrium
    is no model error (each would hold another station): ConfigError."""
    if truth.equilibrium != model.equilibrium:
        raise ConfigError(f'equilibrium = {truth.equilibrium!r} for the plant but '
                          f'{model.equilibrium!r} for the controller: they must share it '
                          '(only the physics constants may differ, as a model error)')
    return {name: getattr(truth, name) / getattr(model, name) - 1.0 for name in PHYSICS
            if getattr(truth, name) != getattr(model, name)}


def model_error_text(errors: dict[str, float]) -> str:
    """``subsatellite_mass +10%, orbit_radius -5%``: a :func:`model_error` in words."""
    return ', '.join(f'{name} {100.0 * error:+.4g}%' for name, error in errors.items())


def rhs(x, tension_accel, r0: float, omega: float, fn: ModuleType = math) -> tuple:
    """dx/dt of the full nonlinear model, eq. (5) corrected (see the module docstring).

    ``x`` is in STATE_NAMES order, ``tension_accel`` is T/m [m/s^2]. ``fn`` provides
    sin, cos and sqrt: :mod:`math` for floats, :mod:`tether_sim.jet` for derivatives.
    """
    phi, wphi, th, wth, ln, v = x
    sphi, cphi = fn.sin(phi), fn.cos(phi)
    sth, cth = fn.sin(th), fn.cos(th)
    w = wth + omega  # inertial in-plane rate of the tether line
    om2 = omega * omega
    rm2 = r0 * r0 + ln * ln + 2.0 * r0 * ln * cth * cphi
    q = r0 * r0 * r0 / (rm2 * fn.sqrt(rm2))  # (r0 / r_m)^3
    g = 1.0 - q
    dwphi = -2.0 * v / ln * wphi - sphi * cphi * w * w - om2 * r0 / ln * cth * sphi * g
    dwth = (-2.0 * v / ln * w + 2.0 * (sphi / cphi) * w * wphi
            - om2 * r0 * sth / (ln * cphi) * g)
    dv = (ln * wphi * wphi + ln * cphi * cphi * w * w - om2 * q * ln
          + om2 * r0 * cth * cphi * g + tension_accel)
    return (wphi, dwphi, wth, dwth, v, dv)


def derivative(system: TetherSystem, x, tension: float) -> np.ndarray:
    """dx/dt as an array for a tension T [N] (convenience for analysis and tests)."""
    return np.array(rhs(tuple(float(s) for s in x), tension / system.subsatellite_mass,
                        system.orbit_radius, system.orbit_rate))


def taylor2(system: TetherSystem, tension_accel: float | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact value, Jacobian and Hessians of dx/dt at the equilibrium.

    Returns ``(f0, J, H)`` with ``J[i, j] = d f_i / d x_j`` and
    ``H[i, j, k] = d^2 f_i / d x_j d x_k``, at T/m = ``tension_accel`` (default -u),
    so that f(x0 + X) = f0 + J X + X.H.X / 2 + O(|X|^3): eq. (6)'s L0 and Q0.
    """
    a = -system.nominal_acceleration() if tension_accel is None else tension_accel
    xs = jet.Jet.variables(system.equilibrium_state())
    out = rhs(xs, a, system.orbit_radius, system.orbit_rate, jet)
    n = len(STATE_NAMES)
    f0 = np.array([o.value for o in out])
    J = np.array([o.grad for o in out])
    H = np.array([o.hess for o in out])
    assert J.shape == (n, n) and H.shape == (n, n, n)
    return f0, J, H


def jacobi_integral(system: TetherSystem, x, tension: float) -> float:
    """Conserved quantity for constant T [N]: (kinetic - centrifugal - gravity - T l / m).

    Per unit mass [m^2/s^2], in the rotating frame:
    |drho/dt|^2 / 2 - Omega^2 |R_xy|^2 / 2 - mu / r_m - (T / m) l.
    """
    phi, wphi, th, wth, ln, v = (float(s) for s in x)
    r0, omega = system.orbit_radius, system.orbit_rate
    cphi = math.cos(phi)
    kinetic = 0.5 * (v * v + ln * ln * (wphi * wphi + cphi * cphi * wth * wth))
    rx, ry = r0 + ln * cphi * math.cos(th), ln * cphi * math.sin(th)
    centrifugal = 0.5 * omega * omega * (rx * rx + ry * ry)
    rz = ln * math.sin(phi)
    rm = math.sqrt(rx * rx + ry * ry + rz * rz)
    return (kinetic - centrifugal - system.gravitational_parameter / rm
            - tension / system.subsatellite_mass * ln)


def check_state(x, where: str = 'state') -> None:
    """Raise ValueError for a non-finite, singular (|phi| near 90 deg) or l <= 0 state."""
    if len(x) != len(STATE_NAMES):
        raise ConfigError(f'{where}: expected {len(STATE_NAMES)} values '
                          f'({", ".join(STATE_NAMES)}), got {len(x)}')
    for name, value in zip(STATE_NAMES, x):
        if not math.isfinite(value):
            raise ConfigError(f'{where}: {name} = {float(value)!r} is not finite')
    if abs(x[PHI]) >= PHI_LIMIT:
        raise ConfigError(f'{where}: |phi| = {math.degrees(abs(x[PHI])):.3f} deg reaches the '
                          f'singular limit {math.degrees(PHI_LIMIT):.0f} deg of the angles')
    if x[LENGTH] <= 0.0:
        raise ConfigError(f'{where}: length = {float(x[LENGTH])!r} m: a tether needs length > 0')
