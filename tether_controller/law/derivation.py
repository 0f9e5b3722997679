"""From the plant to the law's numbers: expansion, linear part, centre manifold, lambda.

Coordinates (section 3 of Ji & Gao 1993): X = x - x_eq = (x, y, xi) with x = phi,
y = omega_phi and xi = (theta~, omega_theta, l~, v). Everything here works on the exact
second-order Taylor expansion of :func:`tether_sim.model.rhs` (jets, no copied appendix
formulas), so it holds for either equilibrium:

1. linear part, eq. (7): T = -m u + m (-K1 theta~ - K2 omega_theta - K3 l~ - K4 v); K from
   pole placement when not given (:func:`linear_gains`); A^- (eq. 8, :func:`closed_loop`)
   checked Hurwitz by its eigenvalues and by the Routh-Hurwitz conditions of eq. (9)
   (:func:`check_hurwitz`);
2. centre manifold xi = pi(x, y) to second order, eqs. (20)-(24): the 12 coefficients eta and
   the 3 of u~ solve the invariance equation, eq. (22), written for any plant as
   D(pi) A0 z = A^- pi(z) + e4 u~(z) + Q_xi(z, z), with the paper's free parameters
   eta_1^11 = m_bar, eta_1^02 = n_bar, eta_3^02 = p_bar fixed (the linear law fixes u~ = 0)
   (:func:`solve_manifold`);
3. the reduced dynamics on the manifold, y' = -a1^2 x + c30 x^3 + c21 x^2 y + c12 x y^2 +
   c03 y^3, scaled as in eq. (11) (x_ = a1 x, tau = a1 t), give A21 = c21 / a1^3 and
   A03 = c03 / a1, and eq. (18) gives lambda = (A21 + 3 A03) / 4 (:func:`lambda_of`);
4. on average d(A^2)/dt = lambda a1^3 A^4 for the amplitude A^2 = phi^2 + (omega_phi / a1)^2,
   so 1/A^2 grows by -lambda a1^3 (2 pi / Omega) per orbit [rad^-2]: the predicted decay
   (:func:`decay_per_orbit`; :func:`n_bar_for_decay` is its inverse, for ``decay_per_orbit``).

Rupp's law (beyond the paper) is the linear law with K = (0, 0, a Omega^2, b Omega), u~ = 0:
the same Hurwitz check. :func:`tether_controller.law.derive` assembles these.

Bit for bit on every machine: the linear algebra (pole placement, eq. 9, the invariance
solve, the cubic and lambda) runs in exact rational arithmetic on the float64 inputs
(:class:`fractions.Fraction`), A^-'s eigenvalues are the roots of its exact characteristic
polynomial at PREC bits (mpmath, integer arithmetic), and each output is rounded once. No
BLAS, LAPACK or libm result reaches a number; numpy's ``cond`` only guards (README "Bit for
bit across machines").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction as Q

import mpmath
import numpy as np

from tether_controller.params import MANIFOLD_LAWS, ControllerConfig
from tether_sim.model import (LENGTH, LENGTH_RATE, OMEGA_PHI, OMEGA_THETA, PHI, THETA,
                              TetherSystem, taylor2)
from tether_rig.errors import ConfigError, SolverError

MONOMIALS = ('phi^2', 'phi*omega_phi', 'omega_phi^2')  # column order of eta and u~
XI = (THETA, OMEGA_THETA, LENGTH, LENGTH_RATE)  # xi_1..xi_4 in the state vector
FREE_ETA = ((0, 1), (0, 2), (2, 2))  # (xi index, monomial): m_bar, n_bar, p_bar
STRUCTURE_RTOL = 1e-9  # what counts as an exact zero of the expansion, relative
PREC = 200  # bits for A^-'s eigenvalues; every other step is exact
Matrix = list[list[Q]]


@dataclass(frozen=True)
class Expansion:
    """The plant's second-order Taylor expansion at the equilibrium, in section-3 terms."""

    a1: float  # out-of-plane libration frequency [rad/s]
    open_loop: np.ndarray  # B of eq. (6): 4x4 xi-block of L0 under constant tension
    q_xi: np.ndarray  # 4x3: coefficients of phi^2, phi omega_phi, omega_phi^2 in xi'
    coupling_x: np.ndarray  # 4: coefficient of phi xi_j in omega_phi'
    coupling_y: np.ndarray  # 4: coefficient of omega_phi xi_j in omega_phi'


def expand(system: TetherSystem) -> Expansion:
    """Taylor-expand the model and check the structure the method relies on.

    Raises SolverError if the out-of-plane and in-plane blocks are not decoupled at first
    order or the out-of-plane block is not a centre, since the law would then not apply.
    """
    _, J, H = taylor2(system)
    scale = np.max(np.abs(J))
    z, xi = [PHI, OMEGA_PHI], list(XI)
    if np.max(np.abs(J[np.ix_(z, xi)])) > STRUCTURE_RTOL * scale \
            or np.max(np.abs(J[np.ix_(xi, z)])) > STRUCTURE_RTOL * scale:
        raise SolverError('the linearisation does not decouple phi from the in-plane motion')
    a1_sq = -J[OMEGA_PHI, PHI]
    if a1_sq <= 0.0 or abs(J[PHI, OMEGA_PHI] - 1.0) > STRUCTURE_RTOL \
            or abs(J[PHI, PHI]) + abs(J[OMEGA_PHI, OMEGA_PHI]) > STRUCTURE_RTOL * scale:
        raise SolverError(f'the out-of-plane block is not a centre (a1^2 = {a1_sq!r})')
    hz = H[OMEGA_PHI]
    if np.max(np.abs(hz[np.ix_(z, z)])) > STRUCTURE_RTOL * np.max(np.abs(hz)):
        raise SolverError('omega_phi\' has terms even in (phi, omega_phi): the reduced '
                          'dynamics is not odd, so eq. (18) does not give its stability')
    q_xi = np.array([[0.5 * H[i, PHI, PHI], H[i, PHI, OMEGA_PHI], 0.5 * H[i, OMEGA_PHI, OMEGA_PHI]]
                     for i in XI])
    return Expansion(a1=math.sqrt(a1_sq), open_loop=J[np.ix_(xi, xi)], q_xi=q_xi,
                     coupling_x=hz[PHI, xi].copy(), coupling_y=hz[OMEGA_PHI, xi].copy())


def _exact(a) -> list:
    """A float array (1-D or 2-D) as exact Fractions (every float64 is a dyadic rational)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return [Q(v) for v in a.tolist()]
    return [[Q(v) for v in row] for row in a.tolist()]


def _rounded(a) -> np.ndarray:
    """Fractions (nested lists) as float64, each rounded once to nearest."""
    return np.array(a, dtype=object).astype(float)


def _mat_mul(a: Matrix, b: Matrix) -> Matrix:
    return [[sum((x * y for x, y in zip(r, c)), Q(0)) for c in zip(*b)] for r in a]


def _solve(a: Matrix, b: list[Q]) -> list[Q]:
    """x with a x = b, exactly (Gauss-Jordan: any nonzero pivot will do)."""
    n = len(a)
    m = [list(r) + [v] for r, v in zip(a, b)]
    for j in range(n):
        p = next((i for i in range(j, n) if m[i][j] != 0), None)
        if p is None:
            raise SolverError('singular system in the exact derivation')
        m[j], m[p] = m[p], m[j]
        inv = 1 / m[j][j]
        m[j] = rj = [x * inv for x in m[j]]
        for i in range(n):
            f = m[i][j]
            if i != j and f != 0:
                m[i] = [x - f * y for x, y in zip(m[i], rj)]
    return [r[n] for r in m]


def charpoly(a: np.ndarray) -> list[Q]:
    """(1, c1, ..., cn) of det(s I - a), exactly (Faddeev-LeVerrier)."""
    q = _exact(a)
    n = len(q)
    c = [Q(1)]
    mk = [[Q(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        mk = _mat_mul(q, mk)
        for i in range(n):
            mk[i][i] += c[-1]
        am = _mat_mul(q, mk)
        c.append(-sum(am[i][i] for i in range(n)) / k)
    return c


def place_poles(open_loop: np.ndarray, poles_rad_s: np.ndarray) -> np.ndarray:
    """K (1x4) with eig(open_loop - e4 K) = poles, by Ackermann's formula (single input):
    K = e4' ctrb^-1 phi(B), exactly, each gain rounded once. Real poles only."""
    poles = np.asarray(poles_rad_s)
    if np.iscomplexobj(poles) and np.any(poles.imag != 0.0):
        raise SolverError('place_poles: complex poles are not supported')
    n = open_loop.shape[0]
    b = np.zeros(n)
    b[-1] = 1.0
    ctrb = np.column_stack([np.linalg.matrix_power(open_loop, k) @ b for k in range(n)])
    if np.linalg.cond(ctrb) > 1e14:  # decides only: K below is exact
        raise SolverError('the in-plane motion is not controllable by the tension')
    a = _exact(open_loop)
    cols, v = [], [Q(0)] * (n - 1) + [Q(1)]
    for _ in range(n):  # the rows of ctrb' are A^k e4
        cols.append(v)
        v = [sum((x * y for x, y in zip(r, v)), Q(0)) for r in a]
    row = _solve(cols, [Q(0)] * (n - 1) + [Q(1)])  # e4' ctrb^-1
    coeffs = [Q(1)]  # prod (s - p)
    for p in np.real(poles).tolist():
        coeffs = [x - Q(p) * y for x, y in zip(coeffs + [Q(0)], [Q(0)] + coeffs)]
    phi_a, power = [[Q(0)] * n for _ in range(n)], [[Q(int(i == j)) for j in range(n)]
                                                    for i in range(n)]
    for c in reversed(coeffs):  # c_n I + c_{n-1} A + ... + A^n
        phi_a = [[x + c * y for x, y in zip(r, s)] for r, s in zip(phi_a, power)]
        power = _mat_mul(a, power)
    return _rounded([sum((r * phi_a[i][j] for i, r in enumerate(row)), Q(0))
                     for j in range(n)])


def _routh(a_minus: np.ndarray) -> dict[str, Q]:
    _, c1, c2, c3, c4 = charpoly(a_minus)
    return {'c1': c1, 'c2': c2, 'c3': c3, 'c4': c4,
            'c1 c2 c3 - c3^2 - c1^2 c4': c1 * c2 * c3 - c3 * c3 - c1 * c1 * c4}


def routh_hurwitz(a_minus: np.ndarray) -> dict[str, float]:
    """The conditions of eq. (9) for s^4 + c1 s^3 + c2 s^2 + c3 s + c4; all must be > 0.

    From A^-'s exact characteristic polynomial, each rounded once. c1 = K4 and
    (c2, c3, c4) = the paper's (b1, b2, b3) when A^- has the form of eq. (8).
    """
    return {k: float(v) for k, v in _routh(a_minus).items()}


def _fraction(x: mpmath.mpf) -> Q:
    """An mpf, exactly."""
    sign, man, e, _ = x._mpf_
    man = -int(man) if sign else int(man)
    return Q(man * 2 ** e) if e >= 0 else Q(man, 2 ** -e)


def eigenvalues(a_minus: np.ndarray) -> np.ndarray:
    """Eigenvalues of A^- (complex), by real part, a conjugate pair's positive imaginary
    part first: roots of the exact characteristic polynomial at PREC bits (mpmath: integer
    arithmetic), each part rounded once; a real root has imaginary part 0.0 exactly."""
    c = charpoly(a_minus)
    scale = max(abs(x) for x in c[1:]) or Q(1)
    with mpmath.workprec(PREC):
        roots = mpmath.polyroots([mpmath.mpf(x.numerator) / x.denominator for x in c],
                                 maxsteps=200, extraprec=2 * PREC, cleanup=True)
        parts = [(_fraction(mpmath.re(r)), _fraction(mpmath.im(r))) for r in roots]
    tiny = Q(1, 2 ** (PREC - 20))
    parts = [(re, Q(0) if abs(im) <= abs(re) * tiny + scale * tiny / 2 ** 84 else im)
             for re, im in parts]
    return np.array([complex(float(re), float(im))
                     for re, im in sorted(parts, key=lambda p: (p[0], -p[1]))])


def lie_matrix(a1: float) -> np.ndarray:
    """D with d/dt (c . m(z)) = (D c) . m(z) along z' = A0 z, m = (x^2, x y, y^2)."""
    a1_sq = a1 * a1
    return np.array([[0.0, -a1_sq, 0.0],
                     [2.0, 0.0, -2.0 * a1_sq],
                     [0.0, 1.0, 0.0]])


def equilibrate(a: np.ndarray, sweeps: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ruiz scaling: diag(rows) a diag(cols) with rows and columns of unit max-norm.

    The invariance equations mix units (a1^2 ~ 1e-6 s^-2 beside 1), which would make an
    unscaled solve lose most of its digits.
    """
    rows, cols = np.ones(a.shape[0]), np.ones(a.shape[1])
    for _ in range(sweeps):
        b = rows[:, None] * a * cols
        r = np.sqrt(np.max(np.abs(b), axis=1))
        c = np.sqrt(np.max(np.abs(b), axis=0))
        rows /= np.where(r > 0.0, r, 1.0)
        cols /= np.where(c > 0.0, c, 1.0)
    return rows[:, None] * a * cols, rows, cols


def solve_manifold(exp: Expansion, a_minus: np.ndarray, law: str,
                   free: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(eta 4x3, u~ 3) solving the second-order invariance equation (22).

    ``law`` 'centre_manifold' or 'scheduled' fixes (eta_1^11, eta_1^02, eta_3^02) = ``free``;
    'linear' or 'rupp' fixes u~ = 0, which leaves the manifold of the linear law alone.
    """
    D = lie_matrix(exp.a1)
    e4 = np.eye(4)[3][:, None]
    invariance = np.hstack([np.kron(np.eye(4), D) - np.kron(a_minus, np.eye(3)),
                            -np.kron(e4, np.eye(3))])
    rhs = exp.q_xi.reshape(-1)
    constraints = np.zeros((3, 15))
    if law in MANIFOLD_LAWS:
        for row, (i, k) in enumerate(FREE_ETA):
            constraints[row, 3 * i + k] = 1.0
        targets = np.asarray(free, dtype=float)
    else:
        constraints[:, 12:] = np.eye(3)
        targets = np.zeros(3)
    system = np.vstack([invariance, constraints])
    if np.linalg.cond(equilibrate(system)[0]) > 1e12:  # decides only: w below is exact
        raise SolverError('the centre-manifold equations (23) are singular for this '
                          'configuration: the free parameters do not determine the manifold')
    q = _exact(system)
    a1_sq = Q(exp.a1) * Q(exp.a1)  # D's entries exactly (lie_matrix rounds a1 * a1)
    for i in range(4):
        q[3 * i][3 * i + 1] = -a1_sq
        q[3 * i + 1][3 * i + 2] = -2 * a1_sq
    w = _rounded(_solve(q, _exact(rhs) + [Q(t) for t in targets.tolist()]))
    return w[:12].reshape(4, 3), w[12:]


def _cubic(exp: Expansion, eta: np.ndarray) -> tuple[Q, Q]:
    cx, cy, e = _exact(exp.coupling_x), _exact(exp.coupling_y), _exact(eta)
    c21 = sum((x * r[1] + y * r[0] for x, y, r in zip(cx, cy, e)), Q(0))
    return c21, sum((y * r[2] for y, r in zip(cy, e)), Q(0))


def reduced_cubic(exp: Expansion, eta: np.ndarray) -> dict[str, float]:
    """Coefficients c21 and c03 of omega_phi' on the manifold (those that set lambda),
    exactly, each rounded once."""
    c21, c03 = _cubic(exp, eta)
    return {'c21': float(c21), 'c03': float(c03)}


def lambda_of(exp: Expansion, eta: np.ndarray) -> float:
    """lambda of eq. (18), (c21 / a1^3 + 3 c03 / a1) / 4 in the normalisation of eq. (11),
    exactly from the float eta and a1, rounded once [s^2]."""
    c21, c03 = _cubic(exp, eta)
    a1 = Q(exp.a1)
    return float((c21 / (a1 * a1 * a1) + 3 * c03 / a1) / 4)


def manifold_feedback(u: np.ndarray, gains, eta: np.ndarray) -> np.ndarray:
    """w = u~ - K eta (3), the tension's quadratic part on the manifold per unit mass,
    exactly, each rounded once [m/s^2 per monomial]."""
    k, e = _exact(gains), _exact(eta)
    return _rounded([Q(c) - sum((x * r[j] for x, r in zip(k, e)), Q(0))
                     for j, c in enumerate(np.asarray(u, dtype=float).tolist())])


def decay_per_orbit(lam: float, a1: float, orbit_rate: float) -> float:
    """Predicted growth of 1/A^2 per orbit [rad^-2] for lambda (positive = decay).

    Parameters
    ----------
    lam : float
        lambda of eq. (18) [s^2].
    a1 : float
        Out-of-plane libration frequency [rad/s].
    orbit_rate : float
        Omega [rad/s].
    """
    return -lam * (a1 * a1 * a1) * 2.0 * math.pi / orbit_rate


def n_bar_for_decay(decay: float, lam_at_0: float, lam_per_n_bar: float, a1: float,
                    orbit_rate: float) -> float:
    """n_bar [s^2/rad] whose lambda gives ``decay``: the inverse of :func:`decay_per_orbit`
    through lambda = lam_at_0 + lam_per_n_bar n_bar (affine in n_bar, eqs. (24) and (28)).

    Parameters
    ----------
    decay : float
        Target slope of 1/A^2 [rad^-2 per orbit] (``decay_per_orbit``).
    lam_at_0 : float
        lambda at n_bar = 0 [s^2].
    lam_per_n_bar : float
        d lambda / d n_bar [rad]; not 0.
    a1, orbit_rate : float
        As for :func:`decay_per_orbit` [rad/s].
    """
    lam = -decay * orbit_rate / (2.0 * math.pi * (a1 * a1 * a1))
    return (lam - lam_at_0) / lam_per_n_bar


def linear_gains(config: ControllerConfig, exp: Expansion) -> tuple[float, float, float, float]:
    """K1..K4: given, placed, or Rupp's (0, 0, a Omega^2, b Omega)."""
    if config.law == 'rupp':
        a, b = config.rupp
        omega = config.system.orbit_rate
        return (0.0, 0.0, float(a * omega * omega), float(b * omega))
    if config.gains is not None:
        return tuple(float(k) for k in config.gains)
    poles = np.asarray(config.poles, dtype=float) * config.system.orbit_rate
    return tuple(float(k) for k in place_poles(exp.open_loop, poles))


def closed_loop(exp: Expansion, gains) -> np.ndarray:
    """A^- = B - e4 K, eq. (8)."""
    a_minus = exp.open_loop.copy()
    a_minus[3] -= np.asarray(gains)
    return a_minus


def check_hurwitz(a_minus: np.ndarray, gains, source: str = '') -> tuple[np.ndarray, dict]:
    """Eigenvalues and eq. (9); ConfigError naming ``source`` (what set K) if not Hurwitz.

    The decision reads the exact signs of eq. (9), not the rounded values."""
    eig = eigenvalues(a_minus)
    exact = _routh(a_minus)
    routh = {k: float(v) for k, v in exact.items()}
    failed = [f'{name} = {routh[name]:.6g}' for name, v in exact.items() if not v > 0]
    k = ', '.join(f'K{i + 1} = {g:.6g}' for i, g in enumerate(gains))
    if source:
        k = f'{source} ({k})'
    if failed or np.max(eig.real) >= 0.0:
        raise ConfigError(f'A^- is not Hurwitz for {k}: Routh-Hurwitz (eq. 9) fails at '
                          f'{"; ".join(failed) or "none"}, eigenvalues '
                          + ', '.join(f'{e:.4g}' for e in eig))
    return eig, routh
