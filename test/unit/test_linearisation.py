"""The linearisation of tether_sim.model at both equilibria against closed forms.

Closed forms (derived by hand, checked symbolically below from eq. (5) corrected):

outward x0 (theta = 0), r_c = r0 + l*:
  a1^2 = Omega^2 (4 r0^3 + 6 r0^2 l* + 4 r0 l*^2 + l*^3) / r_c^3
  a2^2 = Omega^2 (3 r0^3 + 3 r0^2 l* + r0 l*^2) / r_c^3
  a3   = Omega^2 (3 r0^3 + 3 r0^2 l* + 3 r0 l*^2 + l*^3) / r_c^3
  u    = Omega^2 (r_c^3 - r0^3) / r_c^2
inward x~0 (theta = pi), r_d = r0 - l*:
  a1^2 = Omega^2 (4 r0^3 - 6 r0^2 l* + 4 r0 l*^2 - l*^3) / r_d^3
  a2^2 = Omega^2 (3 r0^3 - 3 r0^2 l* + r0 l*^2) / r_d^3
  a3   = Omega^2 (3 r0^3 - 3 r0^2 l* + 3 r0 l*^2 - l*^3) / r_d^3
  u    = Omega^2 (r0^3 - r_d^3) / r_d^2

i.e. the inward forms are the outward ones with l* -> -l* (the gravity terms see the
subsatellite at r0 - l*), while the kinematic couplings -2 Omega / l* (omega_theta' on v)
and 2 l* Omega (v' on omega_theta) keep their sign. Under the constant nominal tension the
in-plane block B (eq. 6) has the characteristic polynomial
s^4 + (a2^2 + 4 Omega^2 - a3) s^2 - a2^2 a3: one real pair +-sigma (the length mode,
unstable at constant tension) and one imaginary pair +-i w_in (the in-plane libration),
sigma^2, -w_in^2 = (-P +- sqrt(P^2 + 4 a2^2 a3)) / 2, P = a2^2 + 4 Omega^2 - a3.
The out-of-plane block is a centre at +-i a1.
"""
import functools
import math

import numpy as np
import pytest
import sympy as sp

from tether_sim.model import (LENGTH, LENGTH_RATE, OMEGA_PHI, OMEGA_THETA, PHI, THETA,
                              TetherSystem, taylor2)

MU = 3.986004418e14
IN_PLANE = [THETA, OMEGA_THETA, LENGTH, LENGTH_RATE]
OUT_OF_PLANE = [PHI, OMEGA_PHI]
RTOL = 1e-9  # float64 jets: the gravity terms lose up to ~4 digits to 1 - (r0/r_m)^3


def closed_forms(r0, ls, omega, equilibrium):
    """(a1^2, a2^2, a3, u) of the module docstring."""
    s = 1.0 if equilibrium == 'outward' else -1.0
    l = s * ls  # noqa: E741
    rc = r0 + l
    a1sq = omega ** 2 * (4 * r0 ** 3 + 6 * r0 ** 2 * l + 4 * r0 * l ** 2 + l ** 3) / rc ** 3
    a2sq = omega ** 2 * (3 * r0 ** 3 + 3 * r0 ** 2 * l + r0 * l ** 2) / rc ** 3
    a3 = omega ** 2 * (3 * r0 ** 3 + 3 * r0 ** 2 * l + 3 * r0 * l ** 2 + l ** 3) / rc ** 3
    u = omega ** 2 * s * (rc ** 3 - r0 ** 3) / rc ** 2
    return a1sq, a2sq, a3, u


def in_plane_block(ls, omega, a2sq, a3):
    return np.array([[0.0, 1.0, 0.0, 0.0],
                     [-a2sq, 0.0, 0.0, -2.0 * omega / ls],
                     [0.0, 0.0, 0.0, 1.0],
                     [0.0, 2.0 * ls * omega, a3, 0.0]])


def in_plane_rates(omega, a2sq, a3):
    """(sigma, w_in): the real and the imaginary pair of the in-plane eigenvalues."""
    p = a2sq + 4.0 * omega ** 2 - a3
    disc = math.sqrt(p * p + 4.0 * a2sq * a3)
    return math.sqrt((-p + disc) / 2.0), math.sqrt((p + disc) / 2.0)


# ----------------------------------------------------------------------------- symbolic

def test_in_plane_characteristic_polynomial():
    """det(s I - B) = s^4 + (a2^2 + 4 Omega^2 - a3) s^2 - a2^2 a3 for B of eq. (6)."""
    s, a2, a3, om, ls = sp.symbols('s a2 a3 Omega l_star', positive=True)
    B = sp.Matrix([[0, 1, 0, 0], [-a2 ** 2, 0, 0, -2 * om / ls], [0, 0, 0, 1],
                   [0, 2 * ls * om, a3, 0]])
    char = sp.expand((s * sp.eye(4) - B).det())
    assert sp.expand(char - (s ** 4 + (a2 ** 2 + 4 * om ** 2 - a3) * s ** 2 - a2 ** 2 * a3)) == 0


@functools.lru_cache(maxsize=None)
def symbolic_jacobian(equilibrium):
    """Value and Jacobian of eq. (5) (with -2 v omega_phi / l) at the equilibrium.

    r_m^2 is written R^2 + D with R = r0 +- l* a positive symbol and D (expanded) vanishing
    identically at the equilibrium, so that sqrt(R^2) = R exactly.
    """
    r0, om, ls, R = sp.symbols('r0 Omega l_star R', positive=True)
    x = sp.symbols('phi omega_phi theta omega_theta l v', real=True)
    phi, wphi, th, wth, l, v = x  # noqa: E741
    r_eq = r0 + ls if equilibrium == 'outward' else r0 - ls
    D = sp.expand(r0 ** 2 + l ** 2 + 2 * r0 * l * sp.cos(th) * sp.cos(phi) - r_eq ** 2)
    rm3 = (R ** 2 + D) ** sp.Rational(3, 2)
    g = 1 - r0 ** 3 / rm3
    w = wth + om
    u = om ** 2 * (r_eq ** 3 - r0 ** 3) / r_eq ** 2 * (1 if equilibrium == 'outward' else -1)
    f = [wphi,
         -2 * v / l * wphi - sp.sin(phi) * sp.cos(phi) * w ** 2
         - om ** 2 * r0 / l * sp.cos(th) * sp.sin(phi) * g,
         wth,
         -2 * v / l * w + 2 * sp.tan(phi) * w * wphi
         - om ** 2 * r0 * sp.sin(th) / (l * sp.cos(phi)) * g,
         v,
         l * wphi ** 2 + l * sp.cos(phi) ** 2 * w ** 2 - om ** 2 * r0 ** 3 * l / rm3
         + om ** 2 * r0 * sp.cos(th) * sp.cos(phi) * g - u]
    at = {phi: 0, wphi: 0, th: 0 if equilibrium == 'outward' else sp.pi, wth: 0, l: ls, v: 0}

    def closed(expr):
        return sp.factor(sp.cancel(expr.subs(at).subs(R, r_eq)))
    J = sp.Matrix(6, 6, lambda i, j: closed(f[i].diff(x[j])))
    return (r0, om, ls), J, [closed(fi) for fi in f]


@pytest.mark.parametrize('equilibrium', ['outward', 'inward'])
def test_closed_forms_from_eq5(equilibrium):
    (r0, om, ls), J, f0 = symbolic_jacobian(equilibrium)
    # the closed forms, symbolic (same formulas as closed_forms(), l -> -l inward)
    s = 1 if equilibrium == 'outward' else -1
    l = s * ls  # noqa: E741
    rc = r0 + l
    a1sq = om ** 2 * (4 * r0 ** 3 + 6 * r0 ** 2 * l + 4 * r0 * l ** 2 + l ** 3) / rc ** 3
    a2sq = om ** 2 * (3 * r0 ** 3 + 3 * r0 ** 2 * l + r0 * l ** 2) / rc ** 3
    a3 = om ** 2 * (3 * r0 ** 3 + 3 * r0 ** 2 * l + 3 * r0 * l ** 2 + l ** 3) / rc ** 3
    expected = sp.zeros(6, 6)
    expected[PHI, OMEGA_PHI] = expected[THETA, OMEGA_THETA] = expected[LENGTH, LENGTH_RATE] = 1
    expected[OMEGA_PHI, PHI] = -a1sq
    expected[OMEGA_THETA, THETA] = -a2sq
    expected[OMEGA_THETA, LENGTH_RATE] = -2 * om / ls
    expected[LENGTH_RATE, OMEGA_THETA] = 2 * ls * om
    expected[LENGTH_RATE, LENGTH] = a3
    diff = (J - expected).applyfunc(lambda e: sp.cancel(e))
    assert diff == sp.zeros(6, 6), diff
    assert all(sp.cancel(e) == 0 for e in f0)  # u holds the equilibrium


# ----------------------------------------------------------------------------- numeric

ORBITS = {'LEO 300 km': 6_678_137.0, 'LEO 1000 km': 7_378_137.0, 'GEO': 42_164_000.0}
LENGTHS = {'1 km': 1e3, '20 km': 20e3, '100 km': 100e3}


@pytest.mark.parametrize('equilibrium', ['outward', 'inward'])
@pytest.mark.parametrize('orbit', ORBITS)
@pytest.mark.parametrize('length', LENGTHS)
def test_taylor2_linearisation_matches_closed_forms(equilibrium, orbit, length):
    r0, ls = ORBITS[orbit], LENGTHS[length]
    system = TetherSystem(r0, MU, 500.0, ls, equilibrium)
    omega = system.orbit_rate
    a1sq, a2sq, a3, u = closed_forms(r0, ls, omega, equilibrium)
    assert system.nominal_acceleration() == pytest.approx(u, rel=RTOL)
    f0, J, _ = taylor2(system)
    # u holds the equilibrium, to the roundoff of 1 - (r0 / r_m)^3 times Omega^2 r0
    assert np.max(np.abs(f0[[OMEGA_PHI, OMEGA_THETA]])) < 1e-12 * omega ** 2
    assert abs(f0[LENGTH_RATE]) < 1e-14 * omega ** 2 * r0
    # Exact zeros come out as zeros, or (inward) as sin(pi) = 1.2e-16 times a row entry.
    row_scale = np.max(np.abs(J), axis=1, keepdims=True)
    # block structure: phi decoupled from the in-plane motion at first order
    assert np.all(np.abs(J[np.ix_(OUT_OF_PLANE, IN_PLANE)]) <= 1e-12 * row_scale[OUT_OF_PLANE])
    assert np.all(np.abs(J[np.ix_(IN_PLANE, OUT_OF_PLANE)]) <= 1e-12 * row_scale[IN_PLANE])
    np.testing.assert_allclose(J[np.ix_(OUT_OF_PLANE, OUT_OF_PLANE)],
                               [[0.0, 1.0], [-a1sq, 0.0]], rtol=RTOL, atol=0.0)
    B = J[np.ix_(IN_PLANE, IN_PLANE)]
    expected_b = in_plane_block(ls, omega, a2sq, a3)
    assert np.all(np.abs(B - expected_b) <= RTOL * np.abs(expected_b)
                  + 1e-12 * row_scale[IN_PLANE]), B - expected_b
    # the characteristic polynomial (first) and the frequencies
    char = np.real(np.poly(B)) / omega ** np.arange(5)  # coefficient of s^(4-k) per Omega^k
    p = (a2sq + 4.0 * omega ** 2 - a3) / omega ** 2
    expected = [1.0, 0.0, p, 0.0, -a2sq * a3 / omega ** 4]
    np.testing.assert_allclose(char, expected, rtol=RTOL, atol=1e-9)
    a1 = math.sqrt(a1sq)
    out = np.sort_complex(np.linalg.eigvals(J[np.ix_(OUT_OF_PLANE, OUT_OF_PLANE)]))
    np.testing.assert_allclose(out, [-1j * a1, 1j * a1], rtol=RTOL)
    sigma, w_in = in_plane_rates(omega, a2sq, a3)
    eig = np.linalg.eigvals(B)
    real = np.sort(eig[np.abs(eig.imag) < 1e-6 * omega].real)
    imag = np.sort(eig[np.abs(eig.imag) >= 1e-6 * omega].imag)
    np.testing.assert_allclose(real, [-sigma, sigma], rtol=RTOL)
    np.testing.assert_allclose(imag, [-w_in, w_in], rtol=RTOL)


@pytest.mark.parametrize('equilibrium', ['outward', 'inward'])
def test_short_tether_limit(equilibrium):
    """l* << r0: a1 -> 2 Omega, a2 -> sqrt(3) Omega, a3 -> 3 Omega^2 (Hill's equations),
    sigma^2 -> (-4 + sqrt(52)) / 2 Omega^2, w_in^2 -> (4 + sqrt(52)) / 2 Omega^2."""
    system = TetherSystem(6_678_137.0, MU, 500.0, 1.0, equilibrium)
    omega = system.orbit_rate
    a1sq, a2sq, a3, _ = closed_forms(system.orbit_radius, 1.0, omega, equilibrium)
    assert math.sqrt(a1sq) == pytest.approx(2.0 * omega, rel=1e-6)
    assert a2sq == pytest.approx(3.0 * omega ** 2, rel=1e-6)
    assert a3 == pytest.approx(3.0 * omega ** 2, rel=1e-6)
    sigma, w_in = in_plane_rates(omega, a2sq, a3)
    assert sigma ** 2 == pytest.approx((-4.0 + math.sqrt(52.0)) / 2.0 * omega ** 2, rel=1e-6)
    assert w_in ** 2 == pytest.approx((4.0 + math.sqrt(52.0)) / 2.0 * omega ** 2, rel=1e-6)
