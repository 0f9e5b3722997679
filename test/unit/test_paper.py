"""Ji & Gao (1993) as printed, against the independent sympy derivation of
``test/support/paper_algebra.py`` (outward equilibrium), and tether_controller.law's
numerical derivation against its closed forms. docs/misprints.md summarises the misprints.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from paper_algebra import (COLS, CORRECT_B28, FREE, K1, K2, K3, K4, KS, MASS, MONO, MU, PAPER_B28,
                           PAPER_EQ6, PAPER_ETA, PAPER_U02, PAPER_U11, PAPER_U20, POINTS, ROWS,
                           RTOL_NUMERIC, TABLE, XI, Om, Point, a1, a2, a3, a5, a_minus,
                           char_coeffs, close, closed_form, coeff, expansion, l_, lagrange_eom, ls,
                           lt, manifold, mb, nb, nominal_u, paper_eq5, pb, phi, point,
                           printed_terms, r0, rc, reduced, tau, th, v, wphi, wth)
from tether_controller.law import derive, expand, solve_manifold
from tether_controller.params import ControllerConfig
from tether_sim.model import TetherSystem, rhs
from tether_sim.params import TensionLimits

# ============================================================================ tests


def test_lagrange_eom_matches_model_and_corrected_eq5_not_printed():
    """Eq. (5): the printed sign of 2 v omega_phi / l is wrong; our model.rhs is right."""
    args = (phi, wphi, th, wth, l_, v, tau, r0, Om, ls)
    lag = sp.lambdify(args, [f.subs(rc, r0 + ls) for f in lagrange_eom()], 'math')
    printed = sp.lambdify(args, paper_eq5(+1), 'math')
    corrected = sp.lambdify(args, paper_eq5(-1), 'math')
    rng = np.random.default_rng(5)
    r0v = 6.678e6
    omega = math.sqrt(MU / r0v ** 3)
    wrong_rows = set()
    for _ in range(40):
        ln = rng.uniform(1e3, 1e5)
        x = (rng.uniform(-1.2, 1.2), rng.normal() * omega, rng.uniform(-math.pi, math.pi),
             rng.normal() * omega, ln, rng.normal() * 5.0)
        acc = -rng.uniform(0.0, 3.0) * omega ** 2 * ln
        vals = (*x, acc, r0v, omega, ln)
        ours, pr, co = lag(*vals), printed(*vals), corrected(*vals)
        model = rhs(x, acc, r0v, omega)
        for i in range(6):
            scale = 1e-12 * (omega ** 2 * (ln if i == 5 else 1.0) + abs(ours[i]))
            assert abs(ours[i] - model[i]) < scale, (i, ours[i], model[i])
            assert abs(ours[i] - co[i]) < scale, (i, ours[i], co[i])
            if abs(ours[i] - pr[i]) > 1e3 * scale:
                wrong_rows.add(i)
            assert i == 1 or abs(ours[i] - pr[i]) < scale
    assert wrong_rows == {1}


def test_eom_structure():
    f = lagrange_eom()
    assert sp.diff(f[5], tau) == 1  # T enters as T/m in v' alone
    assert all(sp.diff(f[i], tau) == 0 for i in range(5))
    assert nominal_u() != 0
    # the expansion at x0 under T = -m u: no constant terms, phi decoupled at first order
    for row in ROWS:
        assert expansion()[row][0] == {}
    assert set(expansion()['omega_phi'][1]) == {phi}
    assert set(expansion()['omega_theta'][1]) | set(expansion()['v'][1]) == {th, v, wth, lt}
    # omega_phi' is odd in (phi, omega_phi) and has no phi^2 omega_phi or omega_phi^3 term:
    # the reduced dynamics' cubic terms x^2 y, y^3 come from the manifold alone
    assert coeff('omega_phi', phi ** 2 * wphi) == 0 and coeff('omega_phi', wphi ** 3) == 0


@pytest.mark.parametrize('where', POINTS)
@pytest.mark.parametrize('label', TABLE)
def test_printed_formula(label, where):
    printed, corrected, ours = TABLE[label]
    pt = point(where)
    o, p = pt.num(ours), pt.num(printed)
    if corrected is None:
        assert close(p, o), f'{label}: printed {p} != ours {o}'
    else:
        assert not close(p, o, 1e-6), f'{label}: printed {p} == ours {o}, not a misprint'
        c = pt.num(corrected)
        assert close(c, o), f'{label}: corrected {c} != ours {o}'


def test_eq6_prints_every_term():
    """No term of the derived expansion is missing from eq. (6) (and none is extra)."""
    for row in PAPER_EQ6:
        for deg in (1, 2, 3):
            assert set(printed_terms(row, deg)) == set(expansion()[row][deg]), (row, deg)


def test_misprint_list():
    """The misprints found (docs/misprints.md)."""
    found = [label for label, (_, corrected, _) in TABLE.items() if corrected is not None]
    assert found == [
        'appendix a8',
        "eq. (6) C0 omega_phi' l_tilde*omega_phi*v",
        "eq. (6) Q0 omega_theta' l_tilde*v",
        "eq. (6) C0 omega_theta' l_tilde*omega_theta*v",
        "eq. (6) C0 v' omega_theta*phi**2",
        'eq. (9) b3 = c4',
        'eq. (24) eta_3^20',
        'eq. (24) eta_4^11',
        'eqs. (25)-(27) u^20',
        'eqs. (25)-(27) u^11',
        'eqs. (25)-(27) u^02',
        'text after (24): u~ x^2 term',
        'eq. (11) coefficient of ybar xi_4',
        'eq. (21) LHS = 4 a1^3 lambda',
        'eq. (28) bracket * n_bar = 4 a1^3 lambda',
        'eq. (23) line 5: 2 (eta_2^20 - a1^2 eta_2^02) = ...',
    ]


def test_routh_hurwitz_condition_3_is_the_hurwitz_determinant():
    """Eq. (9) (3): for s^4 + c1 s^3 + c2 s^2 + c3 s + c4, Delta_3 = c1 c2 c3 - c3^2 - c1^2 c4."""
    c = sp.symbols('c1:5')
    H = sp.Matrix([[c[0], c[2], 0], [1, c[1], c[3]], [0, c[0], c[2]]])
    assert sp.expand(H.det() - (c[0] * c[1] * c[2] - c[2] ** 2 - c[0] ** 2 * c[3])) == 0


def printed_eq23(E):
    """The nine equations of (23) as printed (lhs - rhs), for eta values E[(i, col)]."""
    return [
        -a1 ** 2 * E[0, '11'] - E[1, '20'], 2 * (E[0, '20'] - a1 ** 2 * E[0, '02']) - E[1, '11'],
        E[0, '11'] - E[1, '02'],
        -a1 ** 2 * E[1, '11'] + a2 ** 2 * E[0, '20'] + 2 * Om / ls * E[3, '20'],
        2 * (E[1, '20'] - a1 ** 2 * E[1, '02']) + a2 ** 2 * E[0, '20'] - 2 * Om
        + 2 * Om / ls * E[3, '11'],
        E[1, '11'] + a2 ** 2 * E[0, '02'] + 2 * Om / ls * E[3, '02'],
        -a1 ** 2 * E[2, '11'] - E[3, '20'], 2 * (E[2, '20'] - a1 ** 2 * E[2, '02']) - E[3, '11'],
        E[2, '11'] - E[3, '02']]


@pytest.mark.parametrize('where', POINTS)
def test_eq23_lines_other_than_5_hold_for_our_manifold(where):
    pt = point(where)
    for k, residual in enumerate(printed_eq23(manifold()[0])):
        scale = sum(abs(pt.num(term)) for term in sp.Add.make_args(residual))
        r = abs(pt.num(residual))
        if k == 4:
            assert r > 1e-3 * scale  # line 5, the misprint
        else:
            assert r <= 1e-20 * scale, (k + 1, r, scale)


def _printed_eq23_solution():
    """Eq. (23) as printed (eta_1^20 in line 5) solved with the paper's free parameters."""
    E = {(i, c): sp.Symbol(f'E{i}{c}') for i in range(4) for c in COLS}
    eqs = printed_eq23(E) + [E[0, '11'] - mb, E[0, '02'] - nb, E[2, '02'] - pb]
    (sol,) = sp.linsolve(eqs, list(E.values()))
    return dict(zip(E, sol))


def test_eq24_follows_from_the_misprinted_eq23():
    """Provenance: the printed eta_3^20 solves the printed (23); eta_4^11 has m for n."""
    sol = _printed_eq23_solution()
    assert sp.simplify(sol[2, '20'] - PAPER_ETA[2, '20']) == 0
    assert sp.simplify(sol[3, '11'] - ls / (2 * Om) * (2 * Om + 4 * a1 ** 2 * mb
                                                       + a1 ** 2 * a2 ** 2 * nb)) == 0
    assert sp.simplify(sol[3, '11'] - PAPER_ETA[3, '11']) != 0
    for key in PAPER_ETA:
        if key not in ((2, '20'), (3, '11')):
            assert sp.simplify(sol[key] - PAPER_ETA[key]) == 0


def test_eq27_follows_from_the_paper_chain_but_25_26_do_not():
    """(27) = the text's u~ formula with the printed-(23) solution; (25), (26) are not."""
    sol = _printed_eq23_solution()
    E = lambda i, c: sol[i, c]  # noqa: E731
    ux = [K1 * E(0, c) + (K2 - 2 * ls * Om) * E(1, c) + (K3 - a3) * E(2, c) + K4 * E(3, c)
          for c in COLS]
    u20 = ux[0] - a5 - a1 ** 2 * E(3, '20')  # as printed in the text
    u11 = ux[1] + 2 * (E(3, '20') - a1 ** 2 * E(3, '02'))
    u02 = ux[2] - ls + E(3, '11')
    assert sp.simplify(u02 - PAPER_U02) == 0
    assert sp.simplify(u20 - PAPER_U20) != 0 and sp.simplify(u11 - PAPER_U11) != 0


def test_lambda_depends_on_n_bar_only_and_vanishes_with_it():
    lam = reduced()[4]
    assert not lam.free_symbols & {mb, pb, *KS}
    assert lam.subs(nb, 0) == 0


def test_final_law_needs_m_on_the_quadratic_terms():
    """Printed T = -m u + m(-K xi) + u20 phi^2 + ...: u~ solves eq. (22) as an acceleration.

    With T/m = -u - K xi + u~ the manifold is invariant to second order (residual O(|z|^4));
    adding u~ to T without m leaves a residual (1/m - 1) u~ = O(|z|^2) in xi_4'.
    """
    system = TetherSystem(6.678e6, MU, MASS, 2e4)
    pt = point('300 km orbit, l* 20 km')
    m_, n_, p_ = pt.floats(FREE)
    law = derive(ControllerConfig(system=system, limits=TensionLimits(0.0, 1e5),
                                  gains=pt.floats(KS), m_bar=m_, n_bar=n_, p_bar=p_))
    r0v, omega, m = system.orbit_radius, system.orbit_rate, system.subsatellite_mass

    def residual(z, printed):
        X = np.zeros(6)
        X[:2] = z
        mono = np.array([z[0] ** 2, z[0] * z[1], z[1] ** 2])
        X[2:] = law.eta @ mono
        x = system.equilibrium_state() + X
        T = law.tension(x)
        if printed:
            T -= (m - 1.0) * float(np.dot(law.quadratic, mono))
        f = np.array(rhs(tuple(x), T / m, r0v, omega))
        grad = law.eta @ np.array([[2 * z[0], 0.0], [z[1], z[0]], [0.0, 2 * z[1]]])
        return (grad @ f[:2] - f[2:])[3]

    direction = np.array([1.0, 0.7 * law.a1])
    for printed, order in ((False, 4.0), (True, 2.0)):
        r = [abs(residual(eps_ * direction, printed)) for eps_ in (2e-3, 1e-3)]
        assert math.log2(r[0] / r[1]) == pytest.approx(order, abs=0.2), (printed, r)


# ------------------------------------------------ our numerical derivation vs closed forms

NUMERIC_CASES = {
    '20 km, m p zero': ('300 km orbit, l* 20 km', (0.0, None, 0.0)),
    '20 km, m p set': ('300 km orbit, l* 20 km', (50.0, None, 2.0e6)),
    '100 km, m p set': ('300 km orbit, l* 100 km', (-30.0, None, -5.0e5)),
    '5 km, m p set': ('1000 km orbit, l* 5 km', (10.0, None, 1.0e6)),
}


def assert_close_array(ours, exact, rtol=RTOL_NUMERIC):
    """Entry by entry; an exact zero must come out below rtol of the array's scale."""
    ours, exact = np.asarray(ours, float), np.asarray(exact, float)
    floor = rtol * np.max(np.abs(exact))
    bad = np.abs(ours - exact) > rtol * np.abs(exact) + (exact == 0) * floor
    assert not bad.any(), (ours[bad], exact[bad])


@pytest.mark.parametrize('name', NUMERIC_CASES)
def test_law_derive_matches_closed_forms(name):
    """tether_controller.law (jets + float64 solves) against the closed forms, outward."""
    where, free = NUMERIC_CASES[name]
    r0v, lsv = POINTS[where]
    pt = Point(r0v, lsv, free)
    system = TetherSystem(r0v, MU, MASS, lsv)
    m_, n_, p_ = pt.floats(FREE)
    config = ControllerConfig(system=system, limits=TensionLimits(0.0, 1e5),
                              gains=pt.floats(KS), m_bar=m_, n_bar=n_, p_bar=p_)
    law = derive(config)
    num = lambda expr: float(pt.num(expr))  # noqa: E731
    assert float(pt.env[Om]) == pytest.approx(system.orbit_rate, rel=1e-15)
    assert law.gains == pt.floats(KS)
    assert law.a1 == pytest.approx(num(a1), rel=RTOL_NUMERIC)
    assert system.nominal_acceleration() == pytest.approx(num(nominal_u()), rel=RTOL_NUMERIC)
    assert_close_array(law.a_minus, [[num(x) for x in row] for row in a_minus().tolist()])
    for k in range(1, 5):
        assert law.routh[f'c{k}'] == pytest.approx(num(char_coeffs()[k]), rel=RTOL_NUMERIC)
    eta, uu = manifold()
    for i in range(4):
        assert_close_array(law.eta[i], [num(eta[i, c]) for c in COLS])
    assert_close_array(law.quadratic, [num(uu[c]) for c in COLS])
    lam = num(reduced()[4])
    assert law.lam < 0 and law.lam == pytest.approx(lam, rel=RTOL_NUMERIC)
    assert law.predicted_decay_per_orbit == pytest.approx(
        -lam * law.a1 ** 3 * 2 * math.pi / system.orbit_rate, rel=RTOL_NUMERIC)
    # the pieces: law.expand and law.solve_manifold
    exp = expand(system)
    assert_close_array(exp.open_loop, [[num(x) for x in row]
                                       for row in (a_minus() + sp.Matrix(4, 4, lambda i, j:
                                                   KS[j] if i == 3 else 0)).tolist()])
    assert_close_array(exp.q_xi, [[num(coeff(row, mono)) if row else 0.0 for mono in MONO]
                                  for row in (None, 'omega_theta', None, 'v')])
    assert_close_array(exp.coupling_x, [num(coeff('omega_phi', phi * x)) for x in XI])
    assert_close_array(exp.coupling_y, [num(coeff('omega_phi', wphi * x)) for x in XI])
    eta_n, u_n = solve_manifold(exp, law.a_minus, 'centre_manifold', (m_, n_, p_))
    assert_close_array(eta_n, law.eta, 1e-12)
    assert_close_array(u_n, law.quadratic, 1e-12)


@pytest.mark.parametrize('where', POINTS)
def test_printed_eq28_picks_the_destabilising_sign_of_n_bar(where):
    """Printed (28) asks B28 n_bar < 0 with B28 > 0, i.e. n_bar < 0: that gives lambda > 0.

    The corrected bracket is negative, so the law needs n_bar > 0 (outward equilibrium).
    """
    pt = point(where)
    assert pt.num(PAPER_B28) > 0 and pt.num(CORRECT_B28) < 0
    assert pt.num(reduced()[4] / nb) < 0


LAMBDA_CLOSED = -nb * r0 * (8 * ls ** 6 + 65 * ls ** 5 * r0 + 231 * ls ** 4 * r0 ** 2
                            + 473 * ls ** 3 * r0 ** 3 + 590 * ls ** 2 * r0 ** 4
                            + 426 * ls * r0 ** 5 + 144 * r0 ** 6) / (
    8 * (ls + r0) ** sp.Rational(5, 2) * (ls + 2 * r0) ** sp.Rational(3, 2)
    * (ls ** 2 + 2 * ls * r0 + 2 * r0 ** 2) ** sp.Rational(3, 2))


@pytest.mark.parametrize('where', POINTS)
def test_lambda_closed_form(where):
    """lambda = LAMBDA_CLOSED (independent of Omega; -9/4 n_bar for l* << r0)."""
    pt = point(where)
    assert close(pt.num(reduced()[4]), pt.num(LAMBDA_CLOSED))
    limit = sp.limit(LAMBDA_CLOSED.subs(ls, sp.Symbol('q', positive=True) * r0),
                     sp.Symbol('q', positive=True), 0)
    assert sp.simplify(limit + sp.Rational(9, 4) * nb) == 0


def test_closed_forms_are_in_the_physical_symbols():
    """lambda, b3 and the u~ coefficients in r0, Omega, l*, K, m_bar, n_bar, p_bar only."""
    allowed = {r0, Om, ls, *KS, *FREE}
    lam = closed_form(reduced()[4])
    assert lam.free_symbols <= {r0, Om, ls, nb}
    assert closed_form(char_coeffs()[4]).free_symbols <= allowed
    for c in COLS:
        assert closed_form(manifold()[1][c]).free_symbols <= allowed
