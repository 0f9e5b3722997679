"""The time-optimal problem's transcription, shared by ``tether-hil optimal`` (the offline
bound, :mod:`tether_hil.analysis.optimal`, whose docstring describes the NLP and the search)
and law ``mpc`` (:mod:`tether_controller.law.mpc`, which re-solves it from the measured state).

Direct multiple shooting on the plant's own discretisation: one shooting interval per
control period, the tension held over it, the interval's map
:func:`tether_sim.integrator.rk4_hold` on CasADi symbols. CasADi is imported inside the
solves only (the controller package imports light: ``test/unit/test_layers.py``).
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from tether_rig.checks import require_in
from tether_rig.errors import ConfigError, SolverError
from tether_sim.integrator import rk4_hold
from tether_sim.model import (LENGTH, LENGTH_RATE, OMEGA_PHI, OMEGA_THETA, PHI, THETA,
                              TetherSystem, taylor2)
from tether_sim.params import PlantConfig
from tether_sim.plant import Plant

OBJECTIVES = ('time', 'energy')
TERMINAL_THETA_DEG = 1.0  # |theta~| at the end (in-plane terminal condition)
TERMINAL_OMEGA_THETA = 0.02  # |omega_theta| [Omega]
TERMINAL_LENGTH = 0.02  # |l - l*| [l*]
TERMINAL_LENGTH_RATE = 0.02  # |v| [l* Omega]
PHI_BOUND_DEG = 80.0  # keeps the NLP away from the singular |phi| = 90 deg
MARGIN = 1e-3  # relative tightening of the terminal bounds and target in the NLP
CLAIM_RTOL = 1e-6  # relative slack of the path bounds when the re-simulation is checked
START_ORBITS = 1.0  # first horizon of the search
HOLD_ORBITS = 0.5  # the hold of the A-only problem (no in-plane terminal condition) [orbits]
SOLVED = ('Solve_Succeeded', 'Solved_To_Acceptable_Level')
# IPOPT from a neighbouring solution's primal and dual values (law mpc's re-solves): a small
# initial barrier, the start kept close to the bounds it sits on
WARM_OPTIONS = {'ipopt.warm_start_init_point': 'yes', 'ipopt.mu_init': 1e-6,
                'ipopt.warm_start_bound_push': 1e-9, 'ipopt.warm_start_mult_bound_push': 1e-9,
                'ipopt.warm_start_slack_bound_push': 1e-9}


def amplitude(states: np.ndarray, a1: float) -> np.ndarray:
    """Out-of-plane amplitude A = sqrt(phi^2 + (omega_phi / a1)^2) [rad]."""
    return np.hypot(states[:, PHI], states[:, OMEGA_PHI] / a1)


@dataclass(frozen=True)
class OptimalSettings:
    """What is optimised, under which constraints, from how many guesses."""

    target_deg: float = 1.0  # out-of-plane amplitude A to reach [deg]
    terminal_in_plane: bool = True  # end with the in-plane motion at station keeping
    theta_max_deg: float = 30.0  # path constraint |theta~| [deg]
    length_min: float = 0.5  # path constraint on l [l*]
    length_max: float = 1.5
    objective: str = 'time'  # 'time' or 'energy'
    guesses: int = 10  # initial guesses at the optimum's horizon
    seed: int = 0  # of the random guesses
    horizon_orbits: Optional[float] = None  # energy: the horizon; None: ENERGY_HORIZON x N*
    max_orbits: float = 5.0  # the search gives up beyond this horizon
    max_iter: int = 500  # IPOPT iterations per solve (the default case converges in < 250)
    terminal_box: float = 1.0  # share of the in-plane terminal box the NLP ends in (law mpc)
    hold_orbits: Optional[float] = None  # the terminal condition held after the reach
    # [orbits]; None: HOLD_ORBITS without the in-plane terminal condition, 0 with it

    def __post_init__(self) -> None:
        require_in('target_deg', self.target_deg, 0.0, 90.0)
        if not isinstance(self.terminal_in_plane, bool):
            raise ConfigError(f'terminal_in_plane = {self.terminal_in_plane!r}: must be '
                              'true or false')
        require_in('theta_max_deg', self.theta_max_deg, TERMINAL_THETA_DEG, 90.0)
        require_in('length_min', self.length_min, 0.0, 1.0 - TERMINAL_LENGTH)
        require_in('length_max', self.length_max, 1.0 + TERMINAL_LENGTH, math.inf)
        if self.objective not in OBJECTIVES:
            raise ConfigError(f'objective = {self.objective!r}: must be one of '
                              f'{", ".join(OBJECTIVES)}')
        _integer('guesses', self.guesses, 1, 100)
        _integer('seed', self.seed, 0, 2 ** 63 - 1)
        _integer('max_iter', self.max_iter, 1, 100_000)
        require_in('max_orbits', self.max_orbits, 0.0, 100.0)
        if not 0.0 < self.terminal_box <= 1.0:
            raise ConfigError(f'terminal_box = {self.terminal_box!r}: must be in (0, 1] (a '
                              'share of the terminal box)')
        if self.hold_orbits is not None and not (
                isinstance(self.hold_orbits, (int, float)) and not isinstance(
                    self.hold_orbits, bool) and 0.0 <= self.hold_orbits <= self.max_orbits):
            raise ConfigError(f'hold_orbits = {self.hold_orbits!r}: must be a finite number '
                              f'in [0, {self.max_orbits:g}] (max_orbits)')
        if self.horizon_orbits is not None:
            require_in('horizon_orbits', self.horizon_orbits, 0.0, self.max_orbits)
            if self.objective != 'energy':
                raise ConfigError(f'horizon_orbits = {self.horizon_orbits!r}: only the energy '
                                  'objective has a fixed horizon (time finds its own)')

    @property
    def hold(self) -> float:
        """Orbits the terminal condition is held after its first reach: ``hold_orbits``, by
        default ``HOLD_ORBITS`` for the A-only problem (whose reach alone is ill-posed: its
        optimum ends at a path bound, still reeling out) and 0 with the in-plane terminal
        condition (whose box the linear law holds)."""
        if self.hold_orbits is not None:
            return float(self.hold_orbits)
        return 0.0 if self.terminal_in_plane else HOLD_ORBITS


def _integer(name: str, value: int, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f'{name} = {value!r}: must be an integer in {low}..{high}')


@dataclass(frozen=True)
class Solve:
    """One NLP solve reaching the target at ``steps`` periods (and holding it ``tail`` more)."""

    label: str  # the guess or the search step it started from
    steps: int  # N: the node at which the terminal condition is first asked
    status: str  # IPOPT's return status
    terminal_amplitude_deg: float  # of the NLP's own terminal state (the largest A over the
    # nodes N..N + tail with a hold)
    energy: float  # sum (T - T_nom)^2 dt [N^2 s]
    feasible: bool  # solved, and the target (and constraints) met
    iterations: int  # -1: the solve failed (status ``failed: ...``), the guess skipped
    seconds: float
    tensions: np.ndarray = field(repr=False)  # (steps + tail,) T [N], clipped to the band
    nodes: np.ndarray = field(repr=False)  # (6, steps + tail + 1) scaled states
    duals: Optional[tuple[np.ndarray, np.ndarray]] = field(default=None, repr=False)
    # IPOPT's (lam_x, lam_g) at the solution, which warm-start the next solve (law mpc)
    tail: int = 0  # periods of the hold after node N

    def as_dict(self) -> dict:
        return {'guess': self.label, 'steps': self.steps, 'status': self.status,
                'terminal_amplitude_deg': self.terminal_amplitude_deg, 'energy_N2s': self.energy,
                'hold_steps': self.tail, 'feasible': self.feasible,
                'iterations': self.iterations, 'seconds': self.seconds}


class Transcription:
    """The plant's discretisation on CasADi symbols, and the NLP at a horizon N."""

    def __init__(self, plant: PlantConfig, settings: OptimalSettings) -> None:
        self.plant, self.settings = plant, settings
        system = plant.system
        core = Plant(plant)  # the node's own substeps, step and initial state
        integ = core.integrator
        self.period = integ.control_period
        self.x0 = np.array(core.state)
        self.nominal = core.nominal_tension
        omega, ls = system.orbit_rate, system.nominal_length
        self.scale = np.array([1.0, omega, 1.0, omega, ls, ls * omega])
        self.a1 = math.sqrt(-taylor2(system)[1][OMEGA_PHI, PHI])
        self.theta_eq = system.equilibrium_state()[THETA]
        self.substeps = integ.substeps
        self.h = integ.control_period / integ.substeps  # as ZohIntegrator computes it
        self.inv_mass = 1.0 / system.subsatellite_mass
        import casadi

        x, t = casadi.SX.sym('x', 6), casadi.SX.sym('T')
        out = rk4_hold(tuple(x[i] for i in range(6)), t * self.inv_mass, self.h,
                       self.substeps, system.orbit_radius, omega, casadi)
        self.step = casadi.Function('zoh_step', [x, t], [casadi.vertcat(*out)])
        self.band = (-plant.limits.tension_max, -plant.limits.tension_min)  # T bounds [N]
        self.path = self._bounds(terminal=False)
        self._terminal = self._bounds(terminal=settings.terminal_in_plane)
        # periods of the hold: the terminal condition at every node N..N + tail
        self.tail = math.ceil(settings.hold * system.orbit_period / self.period)
        self._solvers: dict = {}  # (N, energy, warm) -> the NLP built once (shared by copies)

    def from_state(self, x0: np.ndarray) -> 'Transcription':
        """This transcription with the initial state ``x0`` (its NLPs shared)."""
        other = copy.copy(self)
        other.x0 = np.array(x0, dtype=float)
        return other

    def _bounds(self, terminal: bool) -> tuple[np.ndarray, np.ndarray]:
        """Scaled (low, high) state bounds of a node after the first."""
        s = self.settings
        phi = math.radians(PHI_BOUND_DEG)
        if terminal:
            shrink = (1.0 - MARGIN) * s.terminal_box
            th = math.radians(TERMINAL_THETA_DEG) * shrink
            wth, dl, dv = (shrink * TERMINAL_OMEGA_THETA, shrink * TERMINAL_LENGTH,
                           shrink * TERMINAL_LENGTH_RATE)
            low = [-phi, -np.inf, self.theta_eq - th, -wth, 1.0 - dl, -dv]
            high = [phi, np.inf, self.theta_eq + th, wth, 1.0 + dl, dv]
        else:
            th = math.radians(s.theta_max_deg)
            low = [-phi, -np.inf, self.theta_eq - th, -np.inf, s.length_min, -np.inf]
            high = [phi, np.inf, self.theta_eq + th, np.inf, s.length_max, np.inf]
        return np.array(low), np.array(high)

    def steps_for(self, orbits: float) -> int:
        return max(2, math.ceil(orbits * self.plant.system.orbit_period / self.period))

    def orbits(self, steps: int) -> float:
        return steps * self.period / self.plant.system.orbit_period

    def amplitude_deg(self, nodes: np.ndarray, first: int = -1) -> float:
        """The largest A of the (scaled) nodes from ``first`` on (default: the last) [deg]."""
        return max(math.degrees(math.hypot(nodes[PHI, k], nodes[OMEGA_PHI, k]
                                           * self.scale[OMEGA_PHI] / self.a1))
                   for k in range(first % nodes.shape[1], nodes.shape[1]))

    def rollout(self, tensions: np.ndarray) -> np.ndarray:
        """Scaled nodes of ``tensions`` simulated and projected into the path bounds after
        each step (a guess for the states that stays finite and in range)."""
        low, high = self.path
        nodes = np.empty((6, tensions.size + 1))
        nodes[:, 0] = self.x0 / self.scale
        s = tuple(self.x0)
        system = self.plant.system
        for k, tension in enumerate(tensions):
            nxt = np.array(rk4_hold(s, tension * self.inv_mass, self.h, self.substeps,
                                    system.orbit_radius, system.orbit_rate))
            z = nxt / self.scale if np.isfinite(nxt).all() else nodes[:, k]
            nodes[:, k + 1] = np.clip(z, low, high)
            s = tuple(nodes[:, k + 1] * self.scale)
        return nodes

    def solve(self, label: str, tensions: np.ndarray, nodes: Optional[np.ndarray] = None,
              energy: bool = False,
              duals: Optional[tuple[np.ndarray, np.ndarray]] = None) -> Solve:
        """The NLP at ``tensions.size`` periods from a guess (nodes: its rollout if None):
        the target reached at node N = ``tensions.size - tail`` and the terminal condition
        held at every node after it.

        ``energy`` False: minimise A_N^2 (with a hold: max A_k^2 over the nodes N..N + tail,
        by an epigraph variable); True: minimise the energy with A_k <= target there.
        ``duals``: IPOPT's multipliers of a neighbouring solution, for a warm start
        (``WARM_OPTIONS``).
        """
        n = tensions.size
        reach = n - self.tail
        nodes = self.rollout(tensions) if nodes is None else nodes
        lbg, ubg = self._constraint_bounds(n, energy)
        lbz = np.repeat(self.path[0][:, None], n + 1, axis=1)
        ubz = np.repeat(self.path[1][:, None], n + 1, axis=1)
        lbz[:, 0] = ubz[:, 0] = self.x0 / self.scale
        lbz[:, reach:] = self._terminal[0][:, None]
        ubz[:, reach:] = self._terminal[1][:, None]
        epigraph = self._epigraph(energy)  # bound, guess of max A_k^2 / target^2 over the tail
        low, high, guess = ([0.0], [np.inf], [(self.amplitude_deg(nodes, reach)
                                               / self.settings.target_deg) ** 2]) \
            if epigraph else ([], [], [])
        solver = self._solver(n, energy, duals is not None)
        extra = {} if duals is None else {'lam_x0': duals[0], 'lam_g0': duals[1]}
        start = time.perf_counter()
        sol = solver(x0=np.concatenate([nodes.ravel(order='F'), tensions, guess]),
                     lbx=np.concatenate([lbz.ravel(order='F'), np.full(n, self.band[0]), low]),
                     ubx=np.concatenate([ubz.ravel(order='F'), np.full(n, self.band[1]), high]),
                     lbg=lbg, ubg=ubg, **extra)
        seconds = time.perf_counter() - start
        stats = solver.stats()
        flat = np.asarray(sol['x']).ravel()
        out_nodes = flat[:6 * (n + 1)].reshape((6, n + 1), order='F')
        out_t = np.clip(flat[6 * (n + 1):7 * n + 6], *self.band)
        amp = self.amplitude_deg(out_nodes, reach)
        status = str(stats['return_status'])
        feasible = status in SOLVED and amp <= (1.0 - MARGIN) * self.settings.target_deg
        return Solve(label, reach, status, amp,
                     float(np.sum((out_t - self.nominal) ** 2) * self.period), feasible,
                     int(stats['iter_count']), seconds, out_t, out_nodes,
                     (np.asarray(sol['lam_x']).ravel(), np.asarray(sol['lam_g']).ravel()),
                     self.tail)

    def _epigraph(self, energy: bool) -> bool:
        """Whether the NLP has the variable s >= A_k^2 / target^2 over a hold (time objective)."""
        return self.tail > 0 and not energy

    def _constraint_bounds(self, n: int, energy: bool) -> tuple[np.ndarray, np.ndarray]:
        """(lbg, ubg): the defects, then the bounds on A_k^2 over the hold's nodes (energy:
        A_k^2 <= target^2; time with a hold: A_k^2 - s <= 0)."""
        if not energy and not self.tail:
            return np.zeros(6 * n), np.zeros(6 * n)
        held = self.tail + 1
        limit = (1.0 - 2.0 * MARGIN) ** 2 if energy else 0.0  # inside the feasibility
        # test's (1 - MARGIN)
        return (np.concatenate([np.zeros(6 * n), np.full(held, -np.inf)]),
                np.concatenate([np.zeros(6 * n), np.full(held, limit)]))

    def _solver(self, n: int, energy: bool, warm_start: bool):
        """The NLP at N = ``n`` periods as an IPOPT solver, built once per (N, objective,
        warm start)."""
        key = (n, energy, warm_start)
        if key not in self._solvers:
            self._solvers[key] = self._build(n, energy, warm_start)
        return self._solvers[key]

    def _build(self, n: int, energy: bool, warm_start: bool):
        import casadi

        z, u = casadi.MX.sym('z', 6, n + 1), casadi.MX.sym('u', 1, n)
        scale = casadi.DM(self.scale)
        reached = self.step.map(n)(z[:, :n] * casadi.repmat(scale, 1, n), u)
        defects = casadi.vec(reached / casadi.repmat(scale, 1, n) - z[:, 1:])
        held = n if not self.tail else slice(n - self.tail, n + 1)  # the nodes A <= target
        a2 = (z[PHI, held] ** 2 + (z[OMEGA_PHI, held] * self.scale[OMEGA_PHI] / self.a1) ** 2) \
            / math.radians(self.settings.target_deg) ** 2
        if self.tail:
            a2 = a2.T
        span = self.band[1] - self.band[0]
        work = casadi.sumsqr((u - self.nominal) / span)
        x = casadi.vertcat(casadi.vec(z), casadi.vec(u))
        if energy:
            objective, g = work, casadi.vertcat(defects, a2)
        elif self._epigraph(energy):
            s = casadi.MX.sym('s')  # max A_k^2 / target^2 over the hold
            objective, g, x = s, casadi.vertcat(defects, a2 - s), casadi.vertcat(x, s)
        else:
            objective, g = a2, defects
        options = {'print_time': False, 'ipopt.print_level': 0, 'ipopt.sb': 'yes',
                   'ipopt.max_iter': self.settings.max_iter, 'ipopt.tol': 1e-9}
        return casadi.nlpsol('optimal', 'ipopt', {'x': x, 'f': objective, 'g': g},
                             options | (WARM_OPTIONS if warm_start else {}))

    def failed(self, label: str, tensions: np.ndarray, err: Exception) -> Solve:
        """The infeasible Solve of a guess whose rollout or NLP raised ``err`` (a rollout
        that leaves the model's domain): ``iterations`` -1, every node the start."""
        nodes = np.repeat((self.x0 / self.scale)[:, None], tensions.size + 1, axis=1)
        return Solve(label, tensions.size - self.tail,
                     f'failed: {type(err).__name__}: {err}'[:200], math.inf, math.inf, False,
                     -1, 0.0, tensions, nodes, tail=self.tail)


def warm(solution: Solve, steps: int, nominal: float) -> tuple[np.ndarray, np.ndarray]:
    """A solution truncated or extended (nominal tension, last node) to ``steps`` periods
    (its hold's included)."""
    n = solution.tensions.size
    if steps <= n:
        return solution.tensions[:steps].copy(), solution.nodes[:, :steps + 1].copy()
    extra = steps - n
    return (np.concatenate([solution.tensions, np.full(extra, nominal)]),
            np.concatenate([solution.nodes, np.repeat(solution.nodes[:, -1:], extra, axis=1)],
                           axis=1))


def terminal_mask(states: np.ndarray, system: TetherSystem, settings: OptimalSettings,
                  a1: float) -> np.ndarray:
    """Which states meet the terminal condition (untightened)."""
    omega, ls = system.orbit_rate, system.nominal_length
    ok = amplitude(states, a1) <= math.radians(settings.target_deg)
    if settings.terminal_in_plane:
        theta_eq = system.equilibrium_state()[THETA]
        ok &= np.abs(states[:, THETA] - theta_eq) <= math.radians(TERMINAL_THETA_DEG)
        ok &= np.abs(states[:, OMEGA_THETA]) <= TERMINAL_OMEGA_THETA * omega
        ok &= np.abs(states[:, LENGTH] - ls) <= TERMINAL_LENGTH * ls
        ok &= np.abs(states[:, LENGTH_RATE]) <= TERMINAL_LENGTH_RATE * ls * omega
    return ok


def search_time(tr: Transcription, attempt: Callable[..., Solve]) -> Solve:
    """Steps 1 and 2 of the search (:mod:`tether_hil.analysis.optimal`): the smallest
    feasible N found; ``attempt(label, tensions, nodes=None, left=None)`` solves one (over N
    periods and the hold's ``tr.tail``)."""
    settings = tr.settings
    limit = tr.steps_for(settings.max_orbits)
    steps = min(limit, tr.steps_for(START_ORBITS))
    sol = attempt('search', np.full(steps + tr.tail, tr.nominal))
    lo = 0
    while not sol.feasible:
        if steps >= limit:
            raise SolverError(f'A <= {settings.target_deg:g} deg is not reached within '
                              f'{settings.max_orbits:g} orbits under the constraints (last: '
                              f'{sol.status}, terminal A {sol.terminal_amplitude_deg:.4g} '
                              'deg)')
        lo, steps = steps, min(limit, 2 * steps)
        sol = attempt('search', *warm(sol, steps + tr.tail, tr.nominal))
    best, low_amp = sol, tr.amplitude_deg(tr.x0[:, None] / tr.scale[:, None])
    halve = False  # regula falsi on log A(N), bisection after a step that did not halve
    target = (1.0 - MARGIN) * settings.target_deg
    while best.steps - lo > 1:
        width = best.steps - lo
        if halve:
            mid = (lo + best.steps) // 2
        else:
            high_amp = best.terminal_amplitude_deg
            frac = math.log(low_amp / target) / math.log(low_amp / high_amp)
            mid = min(best.steps - 1, max(lo + 1, round(lo + frac * width)))
        left = math.ceil(math.log2(max(2, width))) - 1 + settings.guesses
        sol = attempt('search', *warm(best, mid + tr.tail, tr.nominal), left=left)
        if sol.feasible:
            best = sol
        else:
            lo, low_amp = mid, sol.terminal_amplitude_deg
        halve = not halve and best.steps - lo > width // 2
    return best
