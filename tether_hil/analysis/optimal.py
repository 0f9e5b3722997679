"""The time-optimal (or minimum-energy) tension profile: the bound every law is measured
against.

Transcription. Direct multiple shooting on the plant's own discretisation: one shooting
interval per control period, the tension held over it (the zero-order hold), and the
interval's map is :func:`tether_sim.integrator.rk4_hold` evaluated on CasADi symbols (the
model :func:`tether_sim.model.rhs` with ``fn=casadi``), with the plant's substeps
(:func:`tether_sim.integrator.substeps_for`, through :class:`tether_sim.plant.Plant`) and
its step ``h``. There is no second copy of the equations: the NLP's dynamics are the
plant's RK4 step to rounding (``test/unit/test_optimal.py`` checks 1e-12). Decision
variables: the held tension T_k of each period, bounded by the band, and the state at every
node, scaled by (1, Omega, 1, Omega, l*, l* Omega). Path constraints (bounds on every node
after the first): |theta~| <= ``theta_max_deg``, ``length_min`` l* <= l <= ``length_max`` l*.
The terminal condition (``terminal_in_plane``): |theta~| <= 1 deg, |omega_theta| <= 0.02
Omega, |l - l*| <= 0.02 l*, |v| <= 0.02 l* Omega, each tightened by ``MARGIN`` in the NLP so
that the re-simulation, which is not bound by IPOPT's tolerances, meets the untightened one.

Time-optimal with a held tension: the horizon is an integer number N of control periods.
At a fixed N the NLP minimises the terminal out-of-plane amplitude A_N^2 = phi_N^2 +
(omega_phi_N / a1)^2 under the constraints above; N is feasible when that minimum is <=
the target (tightened by ``MARGIN``). The search:

1. bracket: from ``START_ORBITS`` the horizon doubles until feasible (up to
   ``max_orbits``: beyond, SolverError), warm-started from the previous solution;
2. regula falsi on log A(N) between the last infeasible and the first feasible horizon
   (a bisection step after any step that did not halve the bracket), each solve
   warm-started from the feasible solution nearest above (truncated to N periods: the
   optimal pumping is phase-locked to the libration, so it keeps its phase in absolute time);
3. spread: at the N found, the NLP is solved again from every initial guess, cold
   (``guesses``: nominal tension; bang-bang between the band's limits at twice the
   libration frequency, at four phases; random piecewise-constant profiles from ``seed``),
   so that a local optimum is not taken for the limit; if a guess ends lower than the
   search's solution, N is descended from it while it stays feasible.

The result is the best solution (lowest terminal amplitude at the smallest feasible N).
``objective='energy'`` minimises sum((T_k - T_nom)^2) dt with A_N <= target instead, at
``horizon_orbits`` (default ``ENERGY_HORIZON`` x the time-optimal N). Every figure of
:class:`OptimalResult` comes from re-simulating the profile (clipped to the band) with
:class:`tether_sim.plant.Plant`; ``claim_met`` says whether it meets the NLP's claim.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from tether_hil.offline.metrics import amplitude
from tether_hil.offline.trajectory import Trajectory, duration_text
from tether_rig.checks import require_in
from tether_rig.errors import ConfigError, SolverError
from tether_sim.integrator import rk4_hold
from tether_sim.model import LENGTH, LENGTH_RATE, OMEGA_PHI, OMEGA_THETA, PHI, THETA, taylor2
from tether_sim.params import PlantConfig
from tether_sim.plant import NS_PER_S, Plant

OBJECTIVES = ('time', 'energy')
TERMINAL_THETA_DEG = 1.0  # |theta~| at the end (in-plane terminal condition)
TERMINAL_OMEGA_THETA = 0.02  # |omega_theta| [Omega]
TERMINAL_LENGTH = 0.02  # |l - l*| [l*]
TERMINAL_LENGTH_RATE = 0.02  # |v| [l* Omega]
PHI_BOUND_DEG = 80.0  # keeps the NLP away from the singular |phi| = 90 deg
MARGIN = 1e-3  # relative tightening of the terminal bounds and target in the NLP
CLAIM_RTOL = 1e-6  # relative slack of the path bounds when the re-simulation is checked
START_ORBITS = 1.0  # first horizon of the search
ENERGY_HORIZON = 1.5  # energy objective without a horizon: this x the time-optimal N
BANG_PHASES = (0.0, math.pi, 0.5 * math.pi, 1.5 * math.pi)  # of the bang-bang guesses
SOLVED = ('Solve_Succeeded', 'Solved_To_Acceptable_Level')

Report = Callable[[str], None]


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
        if self.horizon_orbits is not None:
            require_in('horizon_orbits', self.horizon_orbits, 0.0, self.max_orbits)
            if self.objective != 'energy':
                raise ConfigError(f'horizon_orbits = {self.horizon_orbits!r}: only the energy '
                                  'objective has a fixed horizon (time finds its own)')


def _integer(name: str, value: int, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f'{name} = {value!r}: must be an integer in {low}..{high}')


@dataclass(frozen=True)
class Solve:
    """One NLP solve at a horizon of ``steps`` periods."""

    label: str  # the guess or the search step it started from
    steps: int
    status: str  # IPOPT's return status
    terminal_amplitude_deg: float  # of the NLP's own terminal state
    energy: float  # sum (T - T_nom)^2 dt [N^2 s]
    feasible: bool  # solved, and the target (and constraints) met
    iterations: int  # -1: the solve failed (status ``failed: ...``), the guess skipped
    seconds: float
    tensions: np.ndarray = field(repr=False)  # (steps,) T [N], clipped to the band
    nodes: np.ndarray = field(repr=False)  # (6, steps + 1) scaled states

    def as_dict(self) -> dict:
        return {'guess': self.label, 'steps': self.steps, 'status': self.status,
                'terminal_amplitude_deg': self.terminal_amplitude_deg, 'energy_N2s': self.energy,
                'feasible': self.feasible, 'iterations': self.iterations,
                'seconds': self.seconds}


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

    def _bounds(self, terminal: bool) -> tuple[np.ndarray, np.ndarray]:
        """Scaled (low, high) state bounds of a node after the first."""
        s = self.settings
        phi = math.radians(PHI_BOUND_DEG)
        if terminal:
            shrink = 1.0 - MARGIN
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

    def amplitude_deg(self, nodes: np.ndarray) -> float:
        """A of the last (scaled) node [deg]."""
        return math.degrees(math.hypot(nodes[PHI, -1], nodes[OMEGA_PHI, -1]
                                       * self.scale[OMEGA_PHI] / self.a1))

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
              energy: bool = False) -> Solve:
        """The NLP at ``tensions.size`` periods from a guess (nodes: its rollout if None).

        ``energy`` False: minimise A_N^2; True: minimise the energy with A_N <= target.
        """
        n = tensions.size
        nodes = self.rollout(tensions) if nodes is None else nodes
        import casadi

        z, u = casadi.MX.sym('z', 6, n + 1), casadi.MX.sym('u', 1, n)
        scale = casadi.DM(self.scale)
        reached = self.step.map(n)(z[:, :n] * casadi.repmat(scale, 1, n), u)
        defects = casadi.vec(reached / casadi.repmat(scale, 1, n) - z[:, 1:])
        a2 = (z[PHI, n] ** 2 + (z[OMEGA_PHI, n] * self.scale[OMEGA_PHI] / self.a1) ** 2) \
            / math.radians(self.settings.target_deg) ** 2
        span = self.band[1] - self.band[0]
        work = casadi.sumsqr((u - self.nominal) / span)
        limit = (1.0 - 2.0 * MARGIN) ** 2  # inside the feasibility test's (1 - MARGIN)
        if energy:
            objective, g = work, casadi.vertcat(defects, a2)
            lbg = np.concatenate([np.zeros(6 * n), [-np.inf]])
            ubg = np.concatenate([np.zeros(6 * n), [limit]])
        else:
            objective, g, lbg, ubg = a2, defects, np.zeros(6 * n), np.zeros(6 * n)
        lbz = np.repeat(self.path[0][:, None], n + 1, axis=1)
        ubz = np.repeat(self.path[1][:, None], n + 1, axis=1)
        lbz[:, 0] = ubz[:, 0] = self.x0 / self.scale
        lbz[:, n], ubz[:, n] = self._terminal
        solver = casadi.nlpsol('optimal', 'ipopt', {
            'x': casadi.vertcat(casadi.vec(z), casadi.vec(u)), 'f': objective, 'g': g},
            {'print_time': False, 'ipopt.print_level': 0, 'ipopt.sb': 'yes',
             'ipopt.max_iter': self.settings.max_iter, 'ipopt.tol': 1e-9})
        start = time.perf_counter()
        sol = solver(x0=np.concatenate([nodes.ravel(order='F'), tensions]),
                     lbx=np.concatenate([lbz.ravel(order='F'), np.full(n, self.band[0])]),
                     ubx=np.concatenate([ubz.ravel(order='F'), np.full(n, self.band[1])]),
                     lbg=lbg, ubg=ubg)
        seconds = time.perf_counter() - start
        stats = solver.stats()
        flat = np.asarray(sol['x']).ravel()
        out_nodes = flat[:6 * (n + 1)].reshape((6, n + 1), order='F')
        out_t = np.clip(flat[6 * (n + 1):], *self.band)
        amp = self.amplitude_deg(out_nodes)
        status = str(stats['return_status'])
        feasible = status in SOLVED and amp <= (1.0 - MARGIN) * self.settings.target_deg
        return Solve(label, n, status, amp,
                     float(np.sum((out_t - self.nominal) ** 2) * self.period), feasible,
                     int(stats['iter_count']), seconds, out_t, out_nodes)

    def failed(self, label: str, tensions: np.ndarray, err: Exception) -> Solve:
        """The infeasible Solve of a guess whose rollout or NLP raised ``err`` (a rollout
        that leaves the model's domain): ``iterations`` -1, every node the start."""
        nodes = np.repeat((self.x0 / self.scale)[:, None], tensions.size + 1, axis=1)
        return Solve(label, tensions.size, f'failed: {type(err).__name__}: {err}'[:200],
                     math.inf, math.inf, False, -1, 0.0, tensions, nodes)

    def guesses(self, steps: int) -> list[tuple[str, np.ndarray]]:
        """The ``settings.guesses`` initial profiles over ``steps`` periods (module doc)."""
        lo, hi = self.band
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        t = np.arange(steps) * self.period
        out = [('nominal', np.full(steps, self.nominal))]
        for phase in BANG_PHASES:
            out.append((f'bang-bang {math.degrees(phase):.0f} deg',
                        mid - half * np.sign(np.sin(2.0 * self.a1 * t + phase) + 1e-300)))
        rng = np.random.default_rng(self.settings.seed)
        libration = 2.0 * math.pi / self.a1 / self.period  # periods per libration
        k = 0
        while len(out) < self.settings.guesses:
            k += 1
            profile = np.empty(steps)
            i = 0
            while i < steps:
                run = max(1, int(rng.uniform(0.125, 0.5) * libration))
                profile[i:i + run] = rng.uniform(lo, hi)
                i += run
            out.append((f'random {k}', profile))
        return out[:self.settings.guesses]


def warm(solution: Solve, steps: int, nominal: float) -> tuple[np.ndarray, np.ndarray]:
    """A solution truncated or extended (nominal tension, last node) to ``steps`` periods."""
    n = solution.steps
    if steps <= n:
        return solution.tensions[:steps].copy(), solution.nodes[:, :steps + 1].copy()
    extra = steps - n
    return (np.concatenate([solution.tensions, np.full(extra, nominal)]),
            np.concatenate([solution.nodes, np.repeat(solution.nodes[:, -1:], extra, axis=1)],
                           axis=1))


@dataclass(frozen=True)
class OptimalResult:
    """The optimal profile, its re-simulation by the plant, and how it was found."""

    settings: OptimalSettings
    plant: PlantConfig
    best: Solve  # the solution kept
    trajectory: Trajectory  # its re-simulation by tether_sim.plant.Plant
    a1: float  # out-of-plane libration frequency [rad/s] (A's scale)
    search: tuple  # Solve of every horizon tried, in order
    spread: tuple  # Solve of every guess at the kept horizon
    solve_seconds: float  # wall time of all solves
    reached_step: Optional[int]  # first re-simulated state meeting the terminal condition
    claim_met: bool
    claim_detail: str

    @property
    def profile(self) -> np.ndarray:
        """The held tensions T_k [N] (negative: pulling)."""
        return self.best.tensions

    @property
    def steps(self) -> int:
        return self.best.steps

    @property
    def orbits_to_target(self) -> Optional[float]:
        """Orbits until the re-simulation first meets the terminal condition; None: never."""
        return None if self.reached_step is None else self.reached_step * \
            self.plant.control_period / self.plant.system.orbit_period

    def summary(self) -> dict:
        """The figures of the re-simulation and of the search (JSON-ready)."""
        traj, s = self.trajectory, self.settings
        theta_eq = self.plant.system.equilibrium_state()[THETA]
        theta = np.degrees(np.abs(traj.states[:, THETA] - theta_eq))
        length = traj.states[:, LENGTH] / self.plant.system.nominal_length
        pulls = -self.profile
        orbits = traj.stamps_ns[-1] / NS_PER_S / self.plant.system.orbit_period
        feasible = [g for g in self.spread if g.feasible]
        key = 'energy' if s.objective == 'energy' else 'terminal_amplitude_deg'
        values = [getattr(g, key) for g in feasible]
        return {
            'objective': s.objective, 'target_deg': s.target_deg,
            'terminal_in_plane': s.terminal_in_plane,
            'orbits_to_target': self.orbits_to_target,
            'claimed_orbits': orbits, 'steps': self.steps,
            'claim_met': self.claim_met, 'claim': self.claim_detail,
            'final_amplitude_deg': math.degrees(float(amplitude(traj.states[-1:], self.a1)[0])),
            'theta_max_deg': float(np.max(theta)),
            'length_min_fraction': float(np.min(length)),
            'length_max_fraction': float(np.max(length)),
            'tension_min_N': float(np.min(pulls)), 'tension_max_N': float(np.max(pulls)),
            'switches_per_orbit': switches(self.profile, self.plant) / orbits,
            'at_band_limit_fraction': at_limit_fraction(self.profile, self.plant),
            'energy_N2s': self.best.energy, 'solver_status': self.best.status,
            'solve_seconds': self.solve_seconds,
            'guesses': len(self.spread), 'guesses_converged': len(feasible),
            f'guesses_best_{key}': min(values) if values else None,
            f'guesses_worst_{key}': max(values) if values else None,
            'search': [g.as_dict() for g in self.search],
            'spread': [g.as_dict() for g in self.spread],
        }


def switches(profile: np.ndarray, plant: PlantConfig) -> int:
    """Crossings of the band's middle by the held tension (a bang-bang switch each)."""
    mid = -0.5 * (plant.limits.tension_min + plant.limits.tension_max)
    side = np.sign(profile - mid)
    side = side[side != 0]
    return int(np.count_nonzero(np.diff(side)))


def at_limit_fraction(profile: np.ndarray, plant: PlantConfig) -> float:
    """Share of the periods held within 1 % of the band at one of its limits."""
    lim = plant.limits
    tol = 0.01 * (lim.tension_max - lim.tension_min)
    pulls = -profile
    return float(np.mean((pulls <= lim.tension_min + tol) | (pulls >= lim.tension_max - tol)))


def resimulate(plant: PlantConfig, profile: np.ndarray) -> Trajectory:
    """The profile held period by period by :class:`tether_sim.plant.Plant`."""
    core = Plant(plant)
    steps = profile.size
    states = np.empty((steps + 1, 6))
    applied, clamped = np.empty(steps), np.zeros(steps, dtype=bool)
    states[0] = core.state
    for k, tension in enumerate(profile.tolist()):
        report = core.step(tension)
        applied[k], clamped[k] = report.applied_tension, report.clamped
        states[k + 1] = core.state
    stamps = np.arange(steps + 1, dtype=np.int64) * core.period_ns
    return Trajectory(stamps, states, profile.copy(), applied, clamped, states)


def terminal_mask(states: np.ndarray, plant: PlantConfig, settings: OptimalSettings,
                  a1: float) -> np.ndarray:
    """Which states meet the terminal condition (untightened)."""
    system = plant.system
    omega, ls = system.orbit_rate, system.nominal_length
    ok = amplitude(states, a1) <= math.radians(settings.target_deg)
    if settings.terminal_in_plane:
        theta_eq = system.equilibrium_state()[THETA]
        ok &= np.abs(states[:, THETA] - theta_eq) <= math.radians(TERMINAL_THETA_DEG)
        ok &= np.abs(states[:, OMEGA_THETA]) <= TERMINAL_OMEGA_THETA * omega
        ok &= np.abs(states[:, LENGTH] - ls) <= TERMINAL_LENGTH * ls
        ok &= np.abs(states[:, LENGTH_RATE]) <= TERMINAL_LENGTH_RATE * ls * omega
    return ok


def orbits_to_terminal(traj: Trajectory, plant: PlantConfig, a1: float,
                       settings: OptimalSettings = OptimalSettings()) -> Optional[float]:
    """The first time [orbits] from which every state of ``traj`` to its end meets the
    terminal condition of ``settings`` (None: its last state does not): any run measured
    as the optimum is, so a law's figure and the bound compare like for like."""
    inside = terminal_mask(traj.states, plant, settings, a1)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    first = int(outside[-1]) + 1 if outside.size else 0
    return float(traj.stamps_ns[first] / NS_PER_S / plant.system.orbit_period)


def check_claim(traj: Trajectory, plant: PlantConfig, settings: OptimalSettings, a1: float
                ) -> tuple[Optional[int], bool, str]:
    """(first state meeting the terminal condition, claim met, why) of a re-simulation."""
    hits = np.flatnonzero(terminal_mask(traj.states, plant, settings, a1))
    first = int(hits[0]) if hits.size else None
    steps = traj.commanded.size
    theta_eq = plant.system.equilibrium_state()[THETA]
    theta = float(np.max(np.abs(traj.states[:, THETA] - theta_eq)))
    length = traj.states[:, LENGTH] / plant.system.nominal_length
    slack = 1.0 + CLAIM_RTOL
    problems = []
    if first is None:
        problems.append(f'the re-simulation never meets the terminal condition within the '
                        f'{steps} periods claimed (final A = '
                        f'{math.degrees(amplitude(traj.states[-1:], a1)[0]):.4g} deg)')
    if theta > math.radians(settings.theta_max_deg) * slack:
        problems.append(f'|theta~| reaches {math.degrees(theta):.4g} deg > '
                        f'{settings.theta_max_deg:g} deg')
    if length.min() < settings.length_min / slack or length.max() > settings.length_max * slack:
        problems.append(f'l ranges over {length.min():.4g}..{length.max():.4g} l*, outside '
                        f'{settings.length_min:g}..{settings.length_max:g} l*')
    if traj.clamped.any():
        problems.append(f'{int(traj.clamped.sum())} tension(s) outside the band')
    if problems:
        return first, False, '; '.join(problems)
    return first, True, (f're-simulated by the plant: terminal condition met at step {first} '
                         f'of {steps}, path constraints held')


def time_optimal(plant: PlantConfig, settings: OptimalSettings = OptimalSettings(),
                 report: Optional[Report] = None) -> OptimalResult:
    """The optimal tension profile for ``plant`` (its band, initial offset, hold), found and
    re-simulated as the module docstring describes.

    ``report`` receives one line per solve (progress). A solve that raises (a guess whose
    rollout leaves the model's domain, an UnphysicalStateError) is reported, kept as a
    failed :class:`Solve` and skipped. ConfigError: settings that cannot apply to ``plant``
    (faults injected, a start outside the path constraints, a start already at the target);
    SolverError: no feasible horizon up to ``max_orbits``.
    """
    say = report or (lambda line: None)
    if plant.faults.active():
        raise ConfigError('the params file injects faults ('
                          + '; '.join(plant.faults.active())
                          + '): the bound is computed for the nominal plant')
    say('transcribing the plant\'s model and hold (CasADi); the first solve builds the NLP')
    tr = Transcription(plant, settings)
    low, high = tr.path
    start = tr.x0 / tr.scale
    if np.any(start < low) or np.any(start > high):
        raise ConfigError('initial_offset: the initial state lies outside the path constraints '
                          f'(|theta~| <= {settings.theta_max_deg:g} deg, '
                          f'{settings.length_min:g}..{settings.length_max:g} l*)')
    if terminal_mask(tr.x0[None, :], plant, settings, tr.a1)[0]:
        raise ConfigError(f'initial_offset: the initial state already meets the terminal '
                          f'condition (A <= {settings.target_deg:g} deg): nothing to optimise')
    started = time.perf_counter()
    search: list[Solve] = []

    def attempt(label: str, tensions: np.ndarray, nodes: Optional[np.ndarray] = None,
                energy: bool = False, into: Optional[list] = None,
                left: Optional[int] = None) -> Solve:
        """One solve; ``left``: about how many solves follow it (None: not known yet)."""
        done = search + spread
        eta = ('' if left is None or not done else
               f'; ETA ~{solve_eta(done, left + 1)} for ~{left + 1} more solve(s)')
        say(f'{label}: solving at N = {len(tensions)} ({tr.orbits(len(tensions)):.3f} orbits), '
            f'solve {len(done) + 1}{eta}')
        try:
            sol = tr.solve(label, tensions, nodes, energy)
        except (ValueError, ArithmeticError, RuntimeError, SolverError) as err:
            if isinstance(err, ConfigError):
                raise
            sol = tr.failed(label, tensions, err)  # it left the model's domain: skip it
        (search if into is None else into).append(sol)
        if sol.iterations < 0:
            say(f'{label}: N = {sol.steps}: {sol.status}; skipped')
            return sol
        what = (f'energy {sol.energy:.4g} N^2 s' if energy
                else f'terminal A {sol.terminal_amplitude_deg:.4g} deg')
        say(f'{label}: N = {sol.steps} ({tr.orbits(sol.steps):.3f} orbits): {sol.status}, '
            f'{what}, {"feasible" if sol.feasible else "infeasible"} '
            f'({sol.iterations} iterations, {sol.seconds:.1f} s)')
        return sol

    spread: list[Solve] = []
    best = _search_time(tr, attempt) if (settings.objective == 'time'
                                         or settings.horizon_orbits is None) else None
    if settings.objective == 'time':
        guesses = tr.guesses(best.steps)
        for k, (label, tensions) in enumerate(guesses):
            attempt(f'guess {label}', tensions, into=spread, left=len(guesses) - k - 1)
        better = [g for g in spread if g.feasible and g.terminal_amplitude_deg
                  < (1.0 - MARGIN) * best.terminal_amplitude_deg]
        if better:
            best = min(better, key=lambda g: g.terminal_amplitude_deg)
            while best.steps > 2:
                lower = attempt('descend', *warm(best, best.steps - 1, tr.nominal))
                if not lower.feasible:
                    break
                best = lower
    else:
        steps = (tr.steps_for(settings.horizon_orbits) if settings.horizon_orbits is not None
                 else math.ceil(ENERGY_HORIZON * best.steps))
        guesses = tr.guesses(steps)
        for k, (label, tensions) in enumerate(guesses):
            attempt(f'guess {label}', tensions, energy=True, into=spread,
                    left=len(guesses) - k - 1)
        feasible = [g for g in spread if g.feasible]
        if not feasible:
            raise SolverError(f'no guess reaches A <= {settings.target_deg:g} deg within '
                              f'{tr.orbits(steps):.3f} orbits under the constraints')
        best = min(feasible, key=lambda g: g.energy)
    traj = resimulate(plant, best.tensions)
    first, met, detail = check_claim(traj, plant, settings, tr.a1)
    return OptimalResult(settings, plant, best, traj, tr.a1, tuple(search), tuple(spread),
                         time.perf_counter() - started, first, met, detail)


def solve_eta(done: Sequence[Solve], solves: int) -> str:
    """``solves`` more solves at the mean time of those ``done``, as ``42 s`` / ``3.5 min``."""
    return duration_text(solves * sum(s.seconds for s in done) / len(done))


def _search_time(tr: Transcription, attempt: Callable[..., Solve]) -> Solve:
    """Steps 1 and 2 of the search (module docstring): the smallest feasible N found."""
    settings = tr.settings
    limit = tr.steps_for(settings.max_orbits)
    steps = min(limit, tr.steps_for(START_ORBITS))
    sol = attempt('search', np.full(steps, tr.nominal))
    lo = 0
    while not sol.feasible:
        if steps >= limit:
            raise SolverError(f'A <= {settings.target_deg:g} deg is not reached within '
                              f'{settings.max_orbits:g} orbits under the constraints (last: '
                              f'{sol.status}, terminal A {sol.terminal_amplitude_deg:.4g} '
                              'deg)')
        lo, steps = steps, min(limit, 2 * steps)
        sol = attempt('search', *warm(sol, steps, tr.nominal))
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
        sol = attempt('search', *warm(best, mid, tr.nominal), left=left)
        if sol.feasible:
            best = sol
        else:
            lo, low_amp = mid, sol.terminal_amplitude_deg
        halve = not halve and best.steps - lo > width // 2
    return best


PROFILE_SOURCE = 'tether-hil optimal'


def profile_record(result: OptimalResult) -> dict:
    """The bag's profile record (JSON values): the tensions, bit for bit, and what they are."""
    s = result.settings
    return {'source': PROFILE_SOURCE, 'objective': s.objective,
            'tensions_N': [float(t) for t in result.profile],
            'orbits_to_target': result.orbits_to_target, 'claim_met': result.claim_met,
            'settings': {'target_deg': s.target_deg, 'terminal_in_plane': s.terminal_in_plane,
                         'theta_max_deg': s.theta_max_deg, 'length_min': s.length_min,
                         'length_max': s.length_max}}
