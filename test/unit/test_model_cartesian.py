"""tether_sim.model.rhs against an independent inertial Cartesian point-mass model.

The Cartesian model here shares nothing with ``tether_sim.model`` but the physics: the main
satellite moves on its circular orbit r_main(t) = r0 (cos Omega t, sin Omega t, 0) in an
Earth-centred inertial (ECI) frame; the subsatellite is a free point mass at r with

    r'' = -mu r / |r|^3 + (T / m) (r - r_main) / |r - r_main|,

T < 0 pulling it towards the main satellite. No constraint holds the length: the tension
history alone makes l = |r - r_main| move. The tension is a function of time and of the
frame-independent l and v = dl/dt only, so both models evaluate it identically.

Conversions (rotating frame: x radial, y along-track, z orbit normal, turning at Omega about
z): rho = l (cos phi cos theta, cos phi sin theta, sin phi), r = Rz(Omega t) ((r0, 0, 0) + rho),
r' = Rz(Omega t) (rho' + Omega z x ((r0, 0, 0) + rho)), and back.

Integrated variable: the ECI position is carried as r = r_main(t) + delta (delta, delta' in ECI
axes), i.e. the same ODE, delta'' = -mu r / |r|^3 + Omega^2 r_main + (T / m) delta / |delta|.
Carrying r itself (|r| ~ 6.7e6 m) makes DOP853's error control at rtol 1e-12 allow ~7e-6 m
per step, 3e-10 of a 20 km tether; delta keeps the error relative to the tether scale.
``test_absolute_eci_form_agrees`` checks that the two forms agree at the coarser accuracy
of the absolute one.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tether_sim.model import STATE_NAMES, TetherSystem, jacobi_integral, rhs

MU = 3.986004418e14
R0 = 6_678_137.0
MASS = 500.0
RTOL = 1e-12

# Tolerance of the comparison, on the scaled state difference: angles [rad], rates / Omega,
# length / l*, v / (l* Omega), and the relative position |rho_model - rho_cartesian| / l*.
# Why 1e-9: both integrations run at rtol 1e-12 with atol 1e-14 of each component's scale,
# so each step commits ~1e-12 relative error and a few thousand steps accumulate ~1e-11
# or less in a non-expanding flow (measured: <= 6e-12 in the closed-loop cases). Under
# constant tension the length mode is unstable (rate ~1.27 Omega for l* << r0), which
# amplifies errors ~3000x per orbit (e^(1.27 * 2 pi)), hence open-loop cases last at most
# ~1 orbit: measured 3e-11 after 0.75 orbit from near the equilibrium (the error grows
# exactly as e^(1.27 Omega t) there), <= 6e-11 with the tether tumbling. 1e-9 leaves over
# an order of margin, while any modelling error is far larger: the misprinted sign of
# 2 v omega_phi / l gives 0.5 over a 20 -> 30 km deployment (the phi amplitude goes as
# l^-1 instead of l^+1; see test_printed_sign_of_eq5_fails), a wrong Coriolis or gravity
# term O(1).
TOL = 1e-9


def rz(t, omega):
    c, s = math.cos(omega * t), math.sin(omega * t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def to_cartesian(x, t, r0, omega):
    """Rotating-frame state -> (delta, delta') in ECI axes, delta = r - r_main."""
    phi, wphi, th, wth, ln, v = x
    cp, sp_, ct, st = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
    e = np.array([cp * ct, cp * st, sp_])
    de = np.array([-sp_ * ct * wphi - cp * st * wth, -sp_ * st * wphi + cp * ct * wth, cp * wphi])
    rho, drho = ln * e, v * e + ln * de
    big = np.array([r0, 0.0, 0.0]) + rho
    vel = drho + omega * np.array([-big[1], big[0], 0.0])  # inertial velocity, rotating axes
    vel_main = np.array([0.0, omega * r0, 0.0])
    rot = rz(t, omega)
    return rot @ rho, rot @ (vel - vel_main)


def from_cartesian(delta, ddelta, t, r0, omega):
    """(delta, delta') in ECI axes -> rotating-frame state (phi, omega_phi, ..., l, v)."""
    rot = rz(t, omega)
    rho = rot.T @ delta
    vel = rot.T @ ddelta + np.array([0.0, omega * r0, 0.0])  # add back the main satellite's
    big = np.array([r0, 0.0, 0.0]) + rho
    drho = vel - omega * np.array([-big[1], big[0], 0.0])
    ln = float(np.linalg.norm(rho))
    phi = math.asin(rho[2] / ln)
    th = math.atan2(rho[1], rho[0])
    v = float(rho @ drho) / ln
    wphi = (drho[2] - math.sin(phi) * v) / (ln * math.cos(phi))
    wth = (rho[0] * drho[1] - rho[1] * drho[0]) / (rho[0] ** 2 + rho[1] ** 2)
    return np.array([phi, wphi, th, wth, ln, v])


def cartesian_rhs(t, y, r0, omega, tension_accel):
    delta, ddelta = y[:3], y[3:]
    r_main = r0 * np.array([math.cos(omega * t), math.sin(omega * t), 0.0])
    r = r_main + delta
    ln = float(np.linalg.norm(delta))
    v = float(delta @ ddelta) / ln
    mu = omega * omega * r0 ** 3
    acc = (-mu * r / float(np.linalg.norm(r)) ** 3 + omega * omega * r_main
           + tension_accel(t, ln, v) * delta / ln)
    return np.concatenate([ddelta, acc])


def absolute_rhs(t, y, r0, omega, tension_accel):
    """The literal form: y = (r, r') in ECI."""
    r, vel = y[:3], y[3:]
    r_main = r0 * np.array([math.cos(omega * t), math.sin(omega * t), 0.0])
    v_main = r0 * omega * np.array([-math.sin(omega * t), math.cos(omega * t), 0.0])
    delta = r - r_main
    ln = float(np.linalg.norm(delta))
    v = float(delta @ (vel - v_main)) / ln
    mu = omega * omega * r0 ** 3
    acc = -mu * r / float(np.linalg.norm(r)) ** 3 + tension_accel(t, ln, v) * delta / ln
    return np.concatenate([vel, acc])


# ----------------------------------------------------------------------------- tensions

def hold_acceleration(r0, omega, ln, equilibrium):
    """u(l) = -T/m holding a radial tether of length l at rest (derived here again)."""
    rc = r0 + ln if equilibrium == 'outward' else r0 - ln
    return omega ** 2 * abs(rc ** 3 - r0 ** 3) / rc ** 2


def make_tension(spec, system):
    """T/m [m/s^2] as f(t, l, v) for a case's tension spec; also the breakpoints [s]."""
    r0, omega, ls, eq = (system.orbit_radius, system.orbit_rate, system.nominal_length,
                         system.equilibrium)
    period = system.orbit_period
    u = hold_acceleration(r0, omega, ls, eq)
    kind = spec[0]
    if kind == 'nominal':  # T = -m u, constant
        return (lambda t, ln, v: -u), []
    if kind == 'length_feedback':  # -m (u + K3 (l - l*) + K4 v): stabilises the length
        k3, k4 = 5.0 * omega ** 2, 2.0 * omega
        return (lambda t, ln, v: -u - k3 * (ln - ls) - k4 * v), []
    if kind == 'steps':  # piecewise constant, open loop: [(until [orbits], factor of u)]
        steps = [(until * period, factor * u) for until, factor in spec[1]]

        def steps_accel(t, ln, v):
            for until, accel in steps:
                if t < until:
                    return -accel
            return -steps[-1][1]
        return steps_accel, [until for until, _ in steps[:-1]]
    if kind == 'track':  # smooth length change by dl [m] over ramp [orbits], tracked
        dl, ramp = spec[1], spec[2] * period
        k3, k4 = 5.0 * omega ** 2, 2.0 * omega

        def track_accel(t, ln, v):
            s = min(t / ramp, 1.0)
            l_ref = ls + dl * 0.5 * (1.0 - math.cos(math.pi * s))
            v_ref = dl * 0.5 * math.pi / ramp * math.sin(math.pi * s) if t < ramp else 0.0
            return (-hold_acceleration(r0, omega, l_ref, eq) - k3 * (ln - l_ref)
                    - k4 * (v - v_ref))
        return track_accel, [ramp]
    raise AssertionError(kind)


# ----------------------------------------------------------------------------- cases

DEG = math.pi / 180.0
# name: (equilibrium, l* [m], offset from the equilibrium (STATE_NAMES order), tension,
#        orbits)
CASES = {
    'near eq, constant nominal T, 20 km': (
        'outward', 20e3, (0.01, 0.0, 1e-4, 0.0, 0.1, 0.0), ('nominal',), 0.75),
    'constant nominal T, leaves the eq (unstable), inward 100 km': (
        'inward', 100e3, (-0.01, 1e-6, 0.01, 0.0, -5.0, 0.0), ('nominal',), 1.0),
    'near eq, length feedback, 20 km': (
        'outward', 20e3, (0.01, 0.0, 0.02, 0.0, 10.0, 0.0), ('length_feedback',), 5.0),
    'near eq, length feedback, inward 1 km': (
        'inward', 1e3, (0.02, 0.0, -0.02, 1e-5, 1.0, 0.0), ('length_feedback',), 5.0),
    'large angles (40, 30 deg), outward 20 km': (
        'outward', 20e3, (40 * DEG, 0.0, 30 * DEG, 0.0, 0.0, 0.0), ('length_feedback',), 4.0),
    'large angles (40, 30 deg), inward 20 km': (
        'inward', 20e3, (40 * DEG, 0.0, 30 * DEG, 0.0, 0.0, 0.0), ('length_feedback',), 4.0),
    'large angles (40, -30 deg), outward 100 km, spinning': (
        'outward', 100e3, (40 * DEG, 2e-4, -30 * DEG, -3e-4, 0.0, 0.0), ('length_feedback',),
        3.0),
    'moving length: T steps, deploy at 8 m/s, 20 km': (
        'outward', 20e3, (0.1, 3e-4, 0.1, 0.0, 0.0, 8.0),
        ('steps', ((0.15, 1.0), (0.35, 1.6), (0.6, 0.9), (1.0, 1.2))), 1.0),
    'moving length: smooth deployment 20 -> 30 km': (
        'outward', 20e3, (0.15, 0.0, 0.05, 0.0, 0.0, 0.0), ('track', 10e3, 2.0), 3.0),
    'moving length: smooth retrieval inward 100 -> 90 km': (
        'inward', 100e3, (-0.2, 1e-4, 0.1, 0.0, 0.0, 0.0), ('track', -10e3, 2.0), 3.0),
}


def run_case(name, model_rhs=rhs, samples=13):
    """Integrate both models; return (system, times, model states, Cartesian states)."""
    equilibrium, ls, offset, spec, orbits = CASES[name]
    system = TetherSystem(R0, MU, MASS, ls, equilibrium)
    r0, omega = system.orbit_radius, system.orbit_rate
    accel, breaks = make_tension(spec, system)
    t_end = orbits * system.orbit_period
    times = np.linspace(0.0, t_end, samples)
    x0 = system.equilibrium_state() + np.array(offset)
    scale = np.array([1.0, omega, 1.0, omega, ls, ls * omega])

    def model(t, x):
        return model_rhs(tuple(x), accel(t, x[4], x[5]), r0, omega)

    y0 = np.concatenate(to_cartesian(x0, 0.0, r0, omega))
    cart_scale = ls * np.array([1.0, 1.0, 1.0, omega, omega, omega])
    xs, ys = integrate(model, x0, times, breaks, 1e-14 * scale), \
        integrate(lambda t, y: cartesian_rhs(t, y, r0, omega, accel), y0, times, breaks,
                  1e-14 * cart_scale)
    return system, times, xs, ys


def integrate(f, y0, times, breaks, atol):
    """DOP853 segment by segment, restarting at the tension's discontinuities."""
    edges = [0.0] + [b for b in breaks if 0.0 < b < times[-1]] + [times[-1]]
    out = np.empty((len(times), len(y0)))
    y = np.array(y0, dtype=float)
    for a, b in zip(edges, edges[1:]):
        inside = (times >= a) & (times <= b)
        t_eval = np.append(times[inside][times[inside] < b], b)
        sol = solve_ivp(f, (a, b), y, method='DOP853', rtol=RTOL, atol=atol, t_eval=t_eval)
        assert sol.success, sol.message
        out[inside] = sol.y.T[:np.count_nonzero(inside)]
        y = sol.y[:, -1]
    return out


def scaled_errors(system, times, xs, ys):
    """Largest scaled state error and relative position error over the samples."""
    r0, omega, ls = system.orbit_radius, system.orbit_rate, system.nominal_length
    scale = np.array([1.0, omega, 1.0, omega, ls, ls * omega])
    state_err, pos_err = 0.0, 0.0
    for t, x, y in zip(times, xs, ys):
        back = from_cartesian(y[:3], y[3:], t, r0, omega)
        d = x - back
        d[2] = math.remainder(d[2], 2.0 * math.pi)
        state_err = max(state_err, float(np.max(np.abs(d) / scale)))
        pos = to_cartesian(x, t, r0, omega)[0]
        pos_err = max(pos_err, float(np.linalg.norm(pos - y[:3])) / ls)
    return state_err, pos_err


def test_conversions_round_trip():
    system = TetherSystem(R0, MU, MASS, 20e3)
    omega = system.orbit_rate
    x = np.array([0.7, 3e-4, 2.5, -2e-4, 23e3, 4.0])
    for t in (0.0, 1234.5, 7e3):
        back = from_cartesian(*to_cartesian(x, t, R0, omega), t, R0, omega)
        assert back == pytest.approx(x, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize('name', CASES)
def test_model_matches_cartesian(name):
    system, times, xs, ys = run_case(name)
    state_err, pos_err = scaled_errors(system, times, xs, ys)
    assert state_err < TOL and pos_err < TOL, (state_err, pos_err)
    # The case does what its name says.
    ls = system.nominal_length
    lengths = xs[:, STATE_NAMES.index('length')]
    if name.startswith('moving length'):
        assert np.ptp(lengths) > 2e3  # kilometres
    if name.startswith('large angles'):
        assert np.max(np.abs(xs[:, 0])) > 35 * DEG
    if 'feedback' in name or 'large' in name:
        assert np.max(np.abs(lengths - ls)) < 0.5 * ls


def test_printed_sign_of_eq5_fails():
    """Negative control: eq. (5) as printed (+2 v omega_phi / l) is far outside TOL."""
    def printed(x, accel, r0, omega):
        f = list(rhs(x, accel, r0, omega))
        f[1] += 4.0 * x[5] / x[4] * x[1]  # -2 v w / l  ->  +2 v w / l
        return tuple(f)

    name = 'moving length: smooth deployment 20 -> 30 km'
    state_err, pos_err = scaled_errors(*run_case(name, model_rhs=printed))
    assert state_err > 1e3 * TOL and pos_err > 1e3 * TOL, (state_err, pos_err)


def test_absolute_eci_form_agrees():
    """The literal (r, r') ECI integration gives the same motion, to its own accuracy.

    DOP853 controls the error relative to |r| ~ r0 there, so the tolerance is r0 / l*
    times coarser: (r0 / l*) * 1e-12 per step ~ 3e-10 for 20 km, times a few thousand steps
    in the worst case; 1e-6 bounds it.
    """
    name = 'near eq, length feedback, 20 km'
    system, times, xs, ys = run_case(name)
    r0, omega, ls = system.orbit_radius, system.orbit_rate, system.nominal_length
    accel, _ = make_tension(CASES[name][3], system)
    x0 = xs[0]
    d, dd = to_cartesian(x0, 0.0, r0, omega)
    r_main, v_main = np.array([r0, 0.0, 0.0]), np.array([0.0, r0 * omega, 0.0])
    sol = solve_ivp(absolute_rhs, (0.0, times[-1]), np.concatenate([r_main + d, v_main + dd]),
                    method='DOP853', rtol=RTOL, atol=1e-14 * r0, t_eval=times,
                    args=(r0, omega, accel))
    assert sol.success
    rel = []
    for t, y, z in zip(times, sol.y.T, ys):
        main = r0 * np.array([math.cos(omega * t), math.sin(omega * t), 0.0])
        rel.append(float(np.linalg.norm(y[:3] - main - z[:3])) / ls)
    assert max(rel) < 1e-6, rel


@pytest.mark.parametrize('name', [n for n in CASES if CASES[n][3] == ('nominal',)])
def test_jacobi_integral_is_conserved_on_the_cartesian_motion(name):
    """model.jacobi_integral is constant along the Cartesian motion under constant T."""
    system, times, _, ys = run_case(name)
    r0, omega, ls = system.orbit_radius, system.orbit_rate, system.nominal_length
    tension = -system.nominal_tension_magnitude()
    values = [jacobi_integral(system, from_cartesian(y[:3], y[3:], t, r0, omega), tension)
              for t, y in zip(times, ys)]
    # The centrifugal and gravity terms are ~(Omega r0)^2 each and cancel down to the
    # tether's ~(Omega l*)^2: roundoff leaves ~3e-16 (Omega r0)^2 (measured), while the
    # kinetic energy exchanged is 2e-4 .. 0.1 (Omega l*)^2 = 2e-9 .. 2e-5 (Omega r0)^2.
    assert np.ptp(values) < 1e-14 * (omega * r0) ** 2, np.ptp(values) / (omega * ls) ** 2
