"""Ji & Gao (1993): an independent sympy derivation (outward equilibrium) and the paper's
printed formulas, transcribed; ``test/unit/test_paper.py`` holds one against the other.

The derivation here shares nothing with ``tether_sim.model`` or ``tether_controller.law``:

1. equations of motion from the Lagrangian per unit mass in the rotating frame,
   L = |dR/dt + Omega z x R|^2 / 2 + mu / |R|, R = (r0, 0, 0) + l (cos phi cos theta,
   cos phi sin theta, sin phi), mu = Omega^2 r0^3, generalised force T/m on l only;
   the mass matrix is checked to be diag(l^2, l^2 cos^2 phi, 1) and inverted as such;
2. eq. (6): the Taylor expansion at x0 = (0, 0, 0, 0, l*, 0) under T = -m u to third
   order, in closed form in r0, Omega, l* (X -> eps X, d^k/d eps^k at 0; |R| is written
   sqrt(rc^2 + D) with D(0) = 0 identically, so sqrt(rc^2) = rc = r0 + l* exactly);
3. eqs. (8)-(9): A^- and its characteristic polynomial;
4. eqs. (20)-(24): the second-order invariance equation of the manifold, solved for the
   12 eta and the 3 coefficients of u~ with eta_1^11 = m_bar, eta_1^02 = n_bar,
   eta_3^02 = p_bar;
5. eqs. (11)-(18): the reduced dynamics on the manifold, scaled as in eq. (11), and
   lambda from solving eq. (16) for (a_0..a_4, lambda) - not from the printed formula.

Each printed formula is transcribed below (``PAPER_*``, ``paper_eq5``), with the scan's
obvious reading errors undone ("i" for l-dot, "omega_mu" for omega_theta, "2r l*^2" for
2 r0 l*^2), and evaluated at a few numeric points with 30 digits. A row of ``TABLE`` says
either 'right' (printed == ours to 1e-10 relative) or 'misprint' (printed != ours, and the
corrected formula == ours). docs/misprints.md summarises the misprints.
"""
from __future__ import annotations

import functools

import numpy as np
import sympy as sp

MU = 3.986004418e14
MASS = 500.0
DIGITS = 30
RTOL = 1e-10  # printed vs ours, both evaluated exactly (30 digits)
RTOL_NUMERIC = 1e-9  # tether_controller.law (float64) vs the closed forms

r0, Om, ls = sp.symbols('r0 Omega l_star', positive=True)
rc = sp.Symbol('r_c', positive=True)  # r0 + l*, see the module docstring
phi, wphi, th, wth, lt, v = XS = sp.symbols('phi omega_phi theta omega_theta l_tilde v',
                                            real=True)
l_, tau, eps = sp.symbols('l tau epsilon', real=True)  # full length, T/m, expansion scale
K1, K2, K3, K4 = KS = sp.symbols('K1:5', real=True)
mb, nb, pb = FREE = sp.symbols('m_bar n_bar p_bar', real=True)
A = sp.symbols('a1:16', positive=True)  # the paper's a_1..a_15 as symbols
a1, a2, a3, a4, a5 = A[:5]
a12 = A[11]
XI = (th, wth, lt, v)  # xi_1..xi_4
ROWS = {'omega_phi': 1, 'omega_theta': 3, 'v': 5}
MONO = (phi ** 2, phi * wphi, wphi ** 2)  # the columns 20, 11, 02 of eta and u~
COLS = ('20', '11', '02')


# ============================================================================ derivation

@functools.lru_cache(maxsize=None)
def lagrange_eom():
    """dx/dt as sympy expressions in (phi, omega_phi, theta, omega_theta, l, v, tau)."""
    q, qd = (phi, th, l_), (wphi, wth, v)
    R = sp.Matrix([r0 + l_ * sp.cos(phi) * sp.cos(th), l_ * sp.cos(phi) * sp.sin(th),
                   l_ * sp.sin(phi)])
    Rd = sp.zeros(3, 1)
    for qi, qdi in zip(q, qd):
        Rd += R.diff(qi) * qdi
    V = Rd + sp.Matrix([-Om * R[1], Om * R[0], 0])
    D = sp.expand(r0 ** 2 + l_ ** 2 + 2 * r0 * l_ * sp.cos(phi) * sp.cos(th) - (r0 + ls) ** 2)
    L = (V.T * V)[0] / 2 + Om ** 2 * r0 ** 3 * (rc ** 2 + D) ** sp.Rational(-1, 2)
    mass = sp.Matrix(3, 3, lambda i, j: L.diff(qd[i]).diff(qd[j]))
    diag = (l_ ** 2, l_ ** 2 * sp.cos(phi) ** 2, 1)
    assert all(sp.simplify(mass[i, j] - (diag[i] if i == j else 0)) == 0
               for i in range(3) for j in range(3))
    force = (0, 0, tau)
    acc = []
    for i in range(3):
        p = L.diff(qd[i])
        rest = sum(p.diff(q[j]) * qd[j] for j in range(3))
        acc.append((L.diff(q[i]) + force[i] - rest) / diag[i])
    return (wphi, acc[0], wth, acc[1], v, acc[2])


def nominal_u():
    """u = -T/m holding x0, from the EOM: v' = 0 at x0 with tau = -u."""
    f = lagrange_eom()[5].subs({phi: 0, wphi: 0, th: 0, wth: 0, l_: ls, v: 0, tau: 0})
    return sp.factor(sp.cancel(f.subs(rc, r0 + ls)))


@functools.lru_cache(maxsize=None)
def expansion():
    """{row: [deg0, deg1, deg2, deg3]}, each a dict monomial -> closed-form coefficient."""
    u = Om ** 2 * (rc ** 3 - r0 ** 3) / rc ** 2
    sub = {phi: eps * phi, wphi: eps * wphi, th: eps * th, wth: eps * wth,
           l_: ls + eps * lt, v: eps * v, tau: -u}
    f = lagrange_eom()
    out = {}
    for name, i in ROWS.items():
        g = f[i].xreplace(sub)
        degrees = []
        for k in range(4):
            poly = sp.Poly(sp.expand(g.subs(eps, 0) / sp.factorial(k)), *XS)
            terms = {sp.Mul(*[x ** e for x, e in zip(XS, mono)]):
                     sp.factor(sp.cancel(c.subs(rc, r0 + ls))) for mono, c in poly.terms()}
            degrees.append({m: c for m, c in terms.items() if c != 0})
            if k < 3:
                g = g.diff(eps)
        out[name] = degrees
    return out


def coeff(row, mono):
    """Closed-form coefficient of ``mono`` in ``row``' (0 if absent)."""
    deg = sp.Poly(mono, *XS).total_degree()
    return expansion()[row][deg].get(mono, sp.Integer(0))


# Downstream algebra works on "generic" coefficients: every closed form that involves r0
# is a placeholder symbol (HOLDERS maps it back), so the solves and eliminations stay
# small; ``closed_form`` substitutes the closed forms, ``Point`` evaluates them numerically.
HOLDERS: dict = {}


def gcoeff(row, mono):
    """Generic coefficient of ``mono`` in ``row``': a placeholder if it involves r0."""
    c = coeff(row, mono)
    if r0 not in c.free_symbols:
        return c
    h = sp.Symbol(f'c[{row}|{mono}]', real=True)
    HOLDERS[h] = c
    return h


def closed_form(expr):
    """A generic expression in r0, Omega, l*, K1..K4, m_bar, n_bar, p_bar only."""
    return sp.sympify(expr).xreplace(HOLDERS)


def derived_a():
    """The a_i (closed forms) as the coefficients they multiply in eq. (6).

    a8 and a12 each multiply two terms; both are checked by the eq. (6) rows of TABLE.
    """
    return {
        a1: sp.sqrt(-coeff('omega_phi', phi)), a2: sp.sqrt(-coeff('omega_theta', th)),
        a3: coeff('v', lt), a4: coeff('v', th ** 2), a5: coeff('v', phi ** 2),
        A[5]: coeff('omega_phi', phi * th ** 2), A[6]: coeff('omega_phi', phi ** 3),
        A[7]: coeff('omega_phi', phi * lt ** 2), A[8]: coeff('omega_theta', th ** 3),
        A[9]: coeff('omega_theta', th * phi ** 2), A[10]: coeff('v', phi ** 2 * lt),
        a12: coeff('omega_phi', phi * lt), A[12]: coeff('v', lt ** 2),
        A[13]: coeff('v', th ** 2 * lt), A[14]: coeff('v', lt ** 3)}


def g_a1():
    """a1, generic."""
    return sp.sqrt(-gcoeff('omega_phi', phi))


@functools.lru_cache(maxsize=None)
def a_minus():
    """A^- of eq. (8) (generic) from the derived linear part: rows xi_1'..xi_4'."""
    rows = [[1 if (i, j) in ((0, 1), (2, 3)) else 0 for j in range(4)] for i in range(4)]
    rows[1] = [gcoeff('omega_theta', x) for x in XI]
    rows[3] = [gcoeff('v', x) - k for x, k in zip(XI, KS)]
    return sp.Matrix(rows)


@functools.lru_cache(maxsize=None)
def char_coeffs():
    """[1, c1, c2, c3, c4] of det(s I - A^-) (generic)."""
    s = sp.Symbol('s')
    char = sp.Poly((s * sp.eye(4) - a_minus()).det(), s)
    return tuple(sp.expand(c) for c in char.all_coeffs())


@functools.lru_cache(maxsize=None)
def manifold():
    """(eta {(i, col): expr}, u~ {col: expr}) solving eq. (22) to second order (generic).

    d/dt pi_i(z) along z' = A0 z equals (A^- pi(z))_i + q_i(z) + delta_i4 u~(z), with q_i the
    derived quadratic terms of xi_i' in (phi, omega_phi), and the paper's free parameters.
    """
    am = a_minus()
    w2 = g_a1() ** 2
    q = [[gcoeff(row, mono) if row else 0 for mono in MONO]
         for row in (None, 'omega_theta', None, 'v')]
    eta = {(i, c): sp.Symbol(f'eta{i + 1}_{c}') for i in range(4) for c in COLS}
    uu = {c: sp.Symbol(f'u{c}') for c in COLS}
    eqs = []
    for i in range(4):
        e20, e11, e02 = (eta[i, c] for c in COLS)
        lhs = (-w2 * e11, 2 * e20 - 2 * w2 * e02, e11)  # d/dt pi_i along x' = y, y' = -a1^2 x
        for k, c in enumerate(COLS):
            rhs_ = (sum(am[i, j] * eta[j, c] for j in range(4)) + q[i][k]
                    + (uu[c] if i == 3 else 0))
            eqs.append(lhs[k] - rhs_)
    eqs += [eta[0, '11'] - mb, eta[0, '02'] - nb, eta[2, '02'] - pb]
    (sol,) = sp.linsolve(eqs, list(eta.values()) + list(uu.values()))
    sol = [sp.factor(x) for x in sol]
    return dict(zip(eta, sol[:12])), dict(zip(COLS, sol[12:]))


@functools.lru_cache(maxsize=None)
def reduced():
    """(A30, A21, A12, A03, lambda) of the reduced dynamics on the manifold, eqs. (11)-(18).

    omega_phi' (all derived terms to third order) on xi = pi(phi, omega_phi), scaled by
    xbar = a1 x, ybar = y, tau = a1 t as in eq. (11); lambda by solving eq. (16) itself.
    """
    eta, _ = manifold()
    x, y, xb, yb = sp.symbols('x y xbar ybar', real=True)
    on = {phi: x, wphi: y}
    for i, s in enumerate(XI):
        on[s] = sum(eta[i, c] * m.xreplace({phi: x, wphi: y}) for c, m in zip(COLS, MONO))
    ydot = sum(gcoeff('omega_phi', m) * m for d in expansion()['omega_phi'][1:] for m in d)
    w = g_a1()
    scaled = sp.expand(ydot.xreplace(on).xreplace({x: xb / w, y: yb}) / w)  # d ybar / d tau
    poly = sp.Poly(scaled, xb, yb)
    assert poly.coeff_monomial(xb) == -1 and poly.coeff_monomial(yb) == 0
    assert all(poly.coeff_monomial(xb ** (2 - k) * yb ** k) == 0 for k in range(3))
    a30, a21, a12_, a03 = (poly.coeff_monomial(xb ** (3 - k) * yb ** k) for k in range(4))
    # eq. (16): dF4/dx ybar - dF4/dy xbar + 2 ybar (A30 x^3 + ...) = lambda (x^2 + y^2)^2
    ab = sp.symbols('abar0:5')
    lam = sp.Symbol('lambda')
    F4 = sum(ab[k] * xb ** (4 - k) * yb ** k for k in range(5))
    ident = sp.expand(F4.diff(xb) * yb - F4.diff(yb) * xb
                      + 2 * yb * (a30 * xb ** 3 + a21 * xb ** 2 * yb + a12_ * xb * yb ** 2
                                  + a03 * yb ** 3) - lam * (xb ** 2 + yb ** 2) ** 2)
    (sol,) = sp.linsolve(sp.Poly(ident, xb, yb).coeffs(), list(ab) + [lam])
    lam_expr = sp.factor(sol[-1])
    assert not lam_expr.free_symbols & set(ab)  # lambda is unique, eq. (18)
    return a30, a21, a12_, a03, lam_expr


# ============================================================================ as printed

RC = r0 + ls
PAPER_A = {  # the appendix
    a1: sp.sqrt((4 * r0 ** 3 + 6 * r0 ** 2 * ls + 4 * r0 * ls ** 2 + ls ** 3) / RC ** 3) * Om,
    a2: sp.sqrt((3 * r0 ** 3 + 3 * r0 ** 2 * ls + r0 * ls ** 2) / RC ** 3) * Om,
    a3: (3 * r0 ** 3 + 3 * r0 ** 2 * ls + 3 * r0 * ls ** 2 + ls ** 3) / RC ** 3 * Om ** 2,
    a4: -(6 * r0 ** 4 * ls + 6 * r0 ** 3 * ls ** 2 + 4 * r0 ** 2 * ls ** 3 + r0 * ls ** 4)
    * Om ** 2 / (2 * RC ** 4),
    a5: -(8 * r0 ** 4 * ls + 14 * r0 ** 3 * ls ** 2 + 16 * r0 ** 2 * ls ** 3
          + 9 * r0 * ls ** 4 + 2 * ls ** 5) * Om ** 2 / (2 * RC ** 4),
    A[5]: (6 * r0 ** 5 + 9 * r0 ** 4 * ls + 10 * r0 ** 3 * ls ** 2 + 5 * r0 ** 2 * ls ** 3
           + r0 * ls ** 4) / (2 * RC ** 5) * Om ** 2,
    A[6]: (16 * r0 ** 5 + 29 * r0 ** 4 * ls + 50 * r0 ** 3 * ls ** 2 + 45 * r0 ** 2 * ls ** 3
           + 21 * r0 * ls ** 4 + 4 * ls ** 5) / (6 * RC ** 5) * Om ** 2,
    A[7]: (10 * r0 ** 3 + 5 * r0 ** 2 * ls + r0 * ls ** 2) * Om ** 2 / RC ** 5,
    A[8]: (12 * r0 ** 5 + 9 * r0 ** 4 * ls + 10 * r0 ** 3 * ls ** 2 + 5 * r0 ** 2 * ls ** 3
           + r0 * ls ** 4) / (6 * RC ** 5) * Om ** 2,
    A[9]: -(27 * r0 ** 4 * ls + 30 * r0 ** 3 * ls ** 2 + 15 * r0 ** 2 * ls ** 3
            + 3 * r0 * ls ** 4) * Om ** 2 / (6 * RC ** 5),
    A[10]: -(4 * r0 ** 5 + 2 * r0 ** 4 * ls + 10 * r0 ** 3 * ls ** 2 + 10 * r0 ** 2 * ls ** 3
             + 5 * r0 * ls ** 4 + ls ** 5) / RC ** 5 * Om ** 2,
    a12: (6 * r0 ** 3 + 4 * r0 ** 2 * ls + r0 * ls ** 2) * Om ** 2 / RC ** 4,
    A[12]: -3 * r0 ** 3 * Om ** 2 / RC ** 4,
    A[13]: -(3 * r0 ** 5 - 3 * r0 ** 4 * ls) * Om ** 2 / RC ** 5,
    A[14]: 4 * r0 ** 3 * Om ** 2 / RC ** 5,
}
CORRECT_A = dict(PAPER_A)
CORRECT_A[A[7]] = -PAPER_A[A[7]]  # a8: the sign (it multiplies phi l~^2 and theta l~^2)

PAPER_U = (3 * r0 ** 2 * ls + 3 * r0 * ls ** 2 + ls ** 3) * Om ** 2 / RC ** 2

# eq. (6): L0 X, Q0(X, X), C0(X, X, X) rows omega_phi', omega_theta', v' as printed.
PAPER_EQ6 = {
    'omega_phi': [0, -a1 ** 2 * phi,
                  -2 * Om * phi * wth + a12 * phi * lt - 2 / ls * wphi * v,
                  A[5] * th ** 2 * phi - wth ** 2 * phi + A[6] * phi ** 3 + A[7] * phi * lt ** 2
                  + 2 / ls * wphi * lt * v],
    'omega_theta': [0, -a2 ** 2 * th - 2 * Om / ls * v,
                    a12 * th * lt - 2 / ls * wth * v + 2 * Om * phi * wphi
                    + 2 * Om / ls * lt * v,
                    A[8] * th ** 3 + A[9] * th * phi ** 2 + A[7] * th * lt ** 2
                    + 2 * phi * wphi * wth + 2 / ls * wth * lt * v
                    - 2 * Om / ls ** 3 * lt ** 2 * v],
    'v': [0, 2 * ls * Om * wth + a3 * lt,
          a4 * th ** 2 + ls * wth ** 2 + 2 * Om * wth * lt + a5 * phi ** 2 + ls * wphi ** 2
          + A[12] * lt ** 2,
          A[13] * th ** 2 * lt + wth ** 2 * lt - 2 * ls * wth * phi ** 2 + A[10] * phi ** 2 * lt
          + wphi ** 2 * lt + A[14] * lt ** 3],
}
# (row, monomial): corrected coefficient, for the misprinted terms of eq. (6)
EQ6_CORRECTIONS = {
    ('omega_theta', lt * v): 2 * Om / ls ** 2,  # Q0: printed 2 Omega / l*
    ('omega_phi', wphi * lt * v): 2 / ls ** 2,  # C0: printed 2 / l*
    ('omega_theta', wth * lt * v): 2 / ls ** 2,  # C0: printed 2 / l*
    ('v', wth * phi ** 2): -2 * ls * Om,  # C0: printed -2 l*, Omega missing
}


def paper_eq5(sign=+1):
    """Eq. (5) as printed (sign=+1: +2 v omega_phi / l) or corrected (sign=-1)."""
    rm3 = (r0 ** 2 + l_ ** 2 + 2 * r0 * l_ * sp.cos(th) * sp.cos(phi)) ** sp.Rational(3, 2)
    g = 1 - r0 ** 3 / rm3
    w = wth + Om
    return (wphi,
            sign * 2 * v / l_ * wphi - sp.sin(2 * phi) / 2 * w ** 2
            - Om ** 2 * r0 / l_ * sp.cos(th) * sp.sin(phi) * g,
            wth,
            -2 * v / l_ * w + 2 * sp.tan(phi) * w * wphi
            - Om ** 2 * r0 * sp.sin(th) / (l_ * sp.cos(phi)) * g,
            v,
            l_ * wphi ** 2 + l_ * sp.cos(phi) ** 2 * w ** 2 - Om ** 2 * r0 ** 3 * l_ / rm3
            + Om ** 2 * r0 * sp.cos(th) * sp.cos(phi) * g + tau)


# eq. (9)
PAPER_B = (K3 - (2 * r0 * ls ** 2 + ls ** 3) * Om ** 2 / RC ** 3 - 2 * Om * K2 / ls
           + 4 * Om ** 2,
           K4 * (3 * r0 ** 3 + 3 * r0 ** 2 * ls + r0 * ls ** 2) * Om ** 2 / RC ** 3
           - 2 * Om * K1 / ls,
           (3 * r0 ** 3 + 3 * r0 ** 2 * ls + r0 * ls ** 2) / RC ** 3
           * (K3 - (3 * r0 ** 3 + 3 * r0 ** 2 * ls + 3 * r0 * ls ** 2 + ls ** 3) / RC ** 3
              * Om ** 2))
CORRECT_B3 = (3 * r0 ** 3 + 3 * r0 ** 2 * ls + r0 * ls ** 2) * Om ** 2 / RC ** 3 * (
    K3 - (3 * r0 ** 3 + 3 * r0 ** 2 * ls + 3 * r0 * ls ** 2 + ls ** 3) / RC ** 3 * Om ** 2)

# eq. (24)
G = ls / (2 * Om) * (4 * a1 ** 2 - a2 ** 2)  # recurring factor l*/(2 Omega) (4 a1^2 - a2^2)
PAPER_ETA = {
    (0, '20'): -a1 ** 2 * nb, (0, '11'): mb, (0, '02'): nb,
    (1, '20'): -a1 ** 2 * mb, (1, '11'): -4 * a1 ** 2 * nb, (1, '02'): mb,
    (2, '20'): ls / (4 * Om) * (2 * Om + 4 * a1 ** 2 * mb + a1 ** 2 * a2 ** 2 * nb)
    + a1 ** 2 * pb,
    (2, '11'): ls / (2 * Om) * (4 * a1 ** 2 - a2 ** 2) * nb, (2, '02'): pb,
    (3, '20'): ls / (2 * Om) * a1 ** 2 * (a2 ** 2 - 4 * a1 ** 2) * nb,
    (3, '11'): ls / (2 * Om) * (2 * Om + 4 * a1 ** 2 * mb + a1 ** 2 * a2 ** 2 * mb),
    (3, '02'): ls / (2 * Om) * (4 * a1 ** 2 - a2 ** 2) * nb,
}
CORRECT_ETA = dict(PAPER_ETA)
CORRECT_ETA[3, '11'] = ls / (2 * Om) * (2 * Om + (4 * a1 ** 2 - a2 ** 2) * mb)
CORRECT_ETA[2, '20'] = CORRECT_ETA[3, '11'] / 2 + a1 ** 2 * pb

# eqs. (25)-(27)
PAPER_U20 = ((2 * ls * Om - K2 + (K3 - a3) * 2 * ls / Om - 2 * ls / Om * a1 ** 2) * a1 ** 2 * mb
             + (-K1 + (K3 - a1) * ls / (2 * Om) * a2 ** 2
                + K4 * (a2 ** 2 - 4 * a1 ** 2) * ls / (2 * Om)
                - ls / (2 * Om) * a1 ** 2 * a2 ** 2) * a1 ** 2 * nb
             + (K3 - a3) * a1 ** 2 * pb + (K3 - a3) * ls - a5 - a1 ** 2 * ls)
PAPER_U11 = ((K1 + (K3 + 2) * ls / Om * 2 * a1 ** 2) * mb
             + (-4 * a1 ** 2 * (K2 - 2 * ls * Om)
                + ls / (2 * Om) * (K3 - a3) * (4 * a1 ** 2 - a2 ** 2)
                + (K4 + 2) * ls / (2 * Om) * a1 ** 2 * a2 ** 2
                - ls / Om * a1 ** 2 * (4 * a1 ** 2 - a2 ** 2)) * nb
             + (K4 + 2) * ls)
PAPER_U02 = ((K2 - 2 * ls * Om + 2 * ls / Om * a1 ** 2) * mb
             + (K1 + ls / (2 * Om) * K4 * (4 * a1 ** 2 - a2 ** 2)
                + ls / (2 * Om) * a1 ** 2 * a2 ** 2) * nb
             + (K3 - a3) * pb)
CORRECT_U20 = ((2 * ls * Om - K2 + (K3 - a3) * G / (2 * a1 ** 2) - G) * a1 ** 2 * mb
               - (K1 + K4 * G) * a1 ** 2 * nb
               + (K3 - a3) * a1 ** 2 * pb + (K3 - a3) * ls / 2 - a5 - a1 ** 2 * ls)
CORRECT_U11 = ((K1 + K4 * G) * mb
               + (-4 * a1 ** 2 * (K2 - 2 * ls * Om) + (K3 - a3) * G - 4 * a1 ** 2 * G) * nb
               + K4 * ls)
CORRECT_U02 = (K2 - 2 * ls * Om + G) * mb + (K1 + K4 * G) * nb + (K3 - a3) * pb

# eq. (28): the bracket B28 with "B28 n_bar < 0"; ours: 4 a1^3 lambda = B28 n_bar
PAPER_B28 = ((ls / (2 * Om) * a1 ** 2 + a1 ** 2 / Om - 3 * a1 ** 2 / Om)
             * (4 * a1 ** 2 - a2 ** 2) + 8 * Om * a1 ** 3)
CORRECT_B28 = ((ls / (2 * Om) * a12 - 2 * a1 ** 2 / Om) * (4 * a1 ** 2 - a2 ** 2)
               + 8 * Om * a1 ** 2)


def e(i, c):
    """eta_{i+1}^{c} of our solution."""
    return manifold()[0][i, c]


def eq21(eta, extra):
    """LHS of eq. (21) (extra = a1: as printed; extra = 1: corrected) = 4 a1^3 lambda."""
    return (extra * a12 * eta(2, '11') - 2 / ls * eta(3, '20')
            - 2 * Om * extra * eta(1, '11') - 6 / ls * a1 ** 2 * eta(3, '02'))


# ============================================================================ the table

def lazy(x):
    return x() if callable(x) else x


def printed_terms(row, deg):
    """{monomial: printed coefficient} of eq. (6) as printed."""
    poly = sp.Poly(sp.sympify(PAPER_EQ6[row][deg]), *XS)
    return {sp.Mul(*[x ** k for x, k in zip(XS, m)]): c for m, c in poly.terms()}


def table():
    """[(label, printed, corrected or None, ours)]; each may be a thunk (evaluated lazily).

    corrected None: the printed formula is right; else it is a misprint.
    """
    rows = []
    for sym, expr in PAPER_A.items():
        corrected = CORRECT_A[sym] if CORRECT_A[sym] is not expr else None
        rows.append((f'appendix {sym}', expr, corrected,
                     functools.partial(lambda s_: derived_a()[s_], sym)))
    for row in PAPER_EQ6:
        for deg in (1, 2, 3):
            for mono, pc in sorted(printed_terms(row, deg).items(),
                                   key=lambda kv: sp.default_sort_key(kv[0])):
                rows.append((f'eq. (6) {["", "L0", "Q0", "C0"][deg]} {row}\' {mono}', pc,
                             EQ6_CORRECTIONS.get((row, mono)),
                             functools.partial(coeff, row, mono)))
    rows.append(('eq. (6) u', PAPER_U, None, nominal_u))
    rows.append(('eq. (9) K4 = c1', K4, None, lambda: char_coeffs()[1]))
    for k, (name, printed) in enumerate(zip(('b1', 'b2', 'b3'), PAPER_B)):
        rows.append((f'eq. (9) {name} = c{k + 2}', printed,
                     CORRECT_B3 if name == 'b3' else None,
                     functools.partial(lambda j: char_coeffs()[j], k + 2)))
    for (i, c), printed in PAPER_ETA.items():
        corrected = CORRECT_ETA[i, c] if CORRECT_ETA[i, c] is not printed else None
        rows.append((f'eq. (24) eta_{i + 1}^{c}', printed, corrected,
                     functools.partial(e, i, c)))
    for c, printed, corrected in zip(COLS, (PAPER_U20, PAPER_U11, PAPER_U02),
                                     (CORRECT_U20, CORRECT_U11, CORRECT_U02)):
        rows.append((f'eqs. (25)-(27) u^{c}', printed, corrected,
                     functools.partial(lambda cc: manifold()[1][cc], c)))

    def text_u20(eta4):  # the u~ formula in the text after (24), x^2 terms
        return (K1 * e(0, '20') + (K2 - 2 * ls * Om) * e(1, '20') + (K3 - a3) * e(2, '20')
                + K4 * e(3, '20') - a5 - a1 ** 2 * e(3, eta4))
    rows.append(('text after (24): u~ x^2 term', lambda: text_u20('20'),
                 lambda: text_u20('11'), lambda: manifold()[1]['20']))
    # eqs. (11)-(12): coefficient of ybar xi_4 in d ybar / d tau (A03 = it times xi_4^02)
    rows.append(('eq. (11) coefficient of ybar xi_4', -2 / (a1 ** 2 * ls), -2 / (a1 * ls),
                 lambda: reduced()[3] / e(3, '02')))
    rows.append(('A03 = -2 xi_4^02 / (a1 l*)', lambda: -2 / (a1 * ls) * e(3, '02'), None,
                 lambda: reduced()[3]))
    rows.append(('A21 = -2 Om xi_2^11 / a1^2 + a12 xi_3^11 / a1^2 - 2 xi_4^20 / (a1 l*)',
                 lambda: (-2 * Om / a1 ** 2 * e(1, '11') / a1 + a12 / a1 ** 2 * e(2, '11') / a1
                          - 2 / (a1 * ls) * e(3, '20') / a1 ** 2), None, lambda: reduced()[1]))
    rows.append(('eq. (18) lambda = (A21 + 3 A03) / 4',
                 lambda: (reduced()[1] + 3 * reduced()[3]) / 4, None, lambda: reduced()[4]))
    rows.append(('eq. (21) LHS = 4 a1^3 lambda', lambda: eq21(e, a1), lambda: eq21(e, 1),
                 lambda: 4 * a1 ** 3 * reduced()[4]))
    rows.append(('eq. (28) bracket * n_bar = 4 a1^3 lambda', PAPER_B28 * nb, CORRECT_B28 * nb,
                 lambda: 4 * a1 ** 3 * reduced()[4]))

    def line5(eta1):  # eq. (22)/(23) line 5 (xy terms of the xi_2 row), right-hand side
        return -(a2 ** 2 * e(0, eta1) - 2 * Om + 2 * Om / ls * e(3, '11'))
    rows.append(('eq. (23) line 5: 2 (eta_2^20 - a1^2 eta_2^02) = ...', lambda: line5('20'),
                 lambda: line5('11'), lambda: 2 * (e(1, '20') - a1 ** 2 * e(1, '02'))))
    return rows


TABLE = {label: (printed, corrected, ours) for label, printed, corrected, ours in table()}


# ============================================================================ numerics

class Point:
    """Numeric values (30 digits) of r0, l*, Omega, K1..K4, the free parameters, the a_i.

    K from the closed-form c1..c4 of eq. (9) with A^- poles at ``poles`` [Omega];
    n_bar None: 1e5 with the sign that makes lambda < 0.
    """

    def __init__(self, r0v, lsv, free=(50.0, None, 2.0e6), poles=(-1.0, -1.5, -2.0, -2.5)):
        env = {r0: sp.Float(r0v, DIGITS), ls: sp.Float(lsv, DIGITS)}
        env[Om] = sp.sqrt(sp.Float(MU, DIGITS) / env[r0] ** 3)
        self.base = dict(env)
        self.env = env
        env.update({k: self.num(x) for k, x in derived_a().items()})
        target = np.real(np.poly(np.array(poles) * float(env[Om])))[1:]
        eqs = [self.num(c) - sp.Float(t, DIGITS) for c, t in zip(char_coeffs()[1:], target)]
        (sol,) = sp.linsolve(eqs, KS)
        env.update(zip(KS, sol))
        m_, n_, p_ = free
        if n_ is None:
            n_ = -1e5 * float(sp.sign(self.num(CORRECT_B28)))
        env.update({mb: sp.Float(m_, DIGITS), nb: sp.Float(n_, DIGITS),
                    pb: sp.Float(p_, DIGITS)})

    def num(self, expr):
        """expr (generic, closed form or in the a_i) at this point."""
        expr = sp.sympify(lazy(expr))
        for h in expr.free_symbols & set(HOLDERS):
            if h not in self.env:
                self.env[h] = sp.N(HOLDERS[h].xreplace(self.base), DIGITS)
        return sp.N(expr.xreplace(self.env), DIGITS)

    def floats(self, syms):
        return tuple(float(self.env[x]) for x in syms)


POINTS = {
    '300 km orbit, l* 20 km': (6.678e6, 2e4),
    '300 km orbit, l* 100 km': (6.678e6, 1e5),
    '1000 km orbit, l* 5 km': (7.378e6, 5e3),
}


@functools.lru_cache(maxsize=None)
def point(name):
    return Point(*POINTS[name])


def close(x, y, rtol=RTOL):
    x, y = complex(x), complex(y)
    return abs(x - y) <= rtol * max(abs(x), abs(y)) or (x == 0 and y == 0)
