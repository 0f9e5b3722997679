"""The centre-manifold tension law of Ji & Gao (1993), derived from the plant model.

One module per seam (import the names from here: they stay importable as before):

* :mod:`~tether_controller.law.derivation`: the plant's second-order Taylor expansion at
  the equilibrium and the equations the law's numbers solve: the linear part, eqs. (6)-(9)
  (pole placement, A^-, Routh-Hurwitz); the centre manifold, eqs. (20)-(24); lambda,
  eq. (18), and the predicted growth of 1/A^2 per orbit;
* :mod:`~tether_controller.law.schedule`: law ``scheduled`` (beyond the paper), n_bar set by
  the out-of-plane amplitude so that the quadratic tension swing fits the band;
* :mod:`~tether_controller.law.pump`: law ``pump`` (beyond the paper, issue 14), a tension
  wave at twice the libration frequency, phase-locked to psi = l phi, on the linear law;
* :mod:`~tether_controller.law.tension_law`: :func:`derive` (config -> :class:`TensionLaw`)
  and the scalar law T = m (-u - K xi + u~(phi, omega_phi)), reading its named
  :class:`Coefficients`;
* :mod:`~tether_controller.law.bank`: :class:`LawBank`, the same tensions on arrays of
  states, bit for bit.

Laws: ``linear`` (eq. (7), u~ = 0), ``rupp`` (T = -m (u + Omega^2 (a l~ + b v / Omega)), the
linear law with K = (0, 0, a Omega^2, b Omega)), ``centre_manifold`` (Ji & Gao),
``scheduled`` and ``pump``; see ``docs/beyond_the_paper.md`` for the centre-manifold and
scheduled laws' method and limits, the README (law pump) for pump's.
"""
from tether_controller.law.bank import LawBank, remainder_array
from tether_controller.law.derivation import (FREE_ETA, MONOMIALS, STRUCTURE_RTOL, XI,
                                              Expansion, charpoly, check_hurwitz, closed_loop,
                                              decay_per_orbit, eigenvalues, equilibrate, expand,
                                              lambda_of, lie_matrix, linear_gains,
                                              manifold_feedback, n_bar_for_decay, place_poles,
                                              reduced_cubic, routh_hurwitz, solve_manifold)
from tether_controller.law.schedule import SIDES, Schedule, derive_schedule, swing_form
from tether_controller.law.tension_law import Coefficients, TensionLaw, derive
from tether_sim.model import STATE_NAMES

__all__ = ['STATE_NAMES', 'MONOMIALS', 'XI', 'FREE_ETA', 'STRUCTURE_RTOL', 'SIDES',
           'Coefficients', 'TensionLaw', 'Schedule', 'LawBank', 'Expansion', 'derive',
           'derive_schedule', 'expand', 'solve_manifold', 'lambda_of', 'reduced_cubic',
           'lie_matrix', 'equilibrate', 'routh_hurwitz', 'place_poles', 'linear_gains',
           'closed_loop', 'check_hurwitz', 'eigenvalues', 'charpoly', 'manifold_feedback',
           'decay_per_orbit', 'n_bar_for_decay', 'swing_form',
           'remainder_array']
