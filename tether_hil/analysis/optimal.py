"""The time-optimal (or minimum-energy) tension profile: the bound every law is measured
against.

Transcription (:mod:`tether_controller.law.transcription`, shared with law ``mpc``). Direct
multiple shooting on the plant's own discretisation: one shooting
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

The hold (``hold_orbits``, :attr:`OptimalSettings.hold`; by default 0.5 orbit for the A-only
problem, ``terminal_in_plane`` False, and none with the in-plane terminal condition): the
profile runs ``tail`` = ceil(hold / period) periods past N, optimised too, with the terminal
condition (A <= target, and the in-plane box if asked) at every node N..N + tail and the
path constraints at every node. Without it the A-only optimum is not viable: it reaches
the target at a path bound still reeling out, and no tension in the band keeps it inside.
The bound is still N (the first reach); the tail only makes the end continuable.

Time-optimal with a held tension: the horizon is an integer number N of control periods.
At a fixed N the NLP minimises the terminal out-of-plane amplitude A_N^2 = phi_N^2 +
(omega_phi_N / a1)^2 (with a hold: the largest A_k^2 over the nodes N..N + tail, by an
epigraph variable) under the constraints above; N is feasible when that minimum is <=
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
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from tether_controller.law.transcription import (CLAIM_RTOL, MARGIN, OptimalSettings, Solve,
                                                 Transcription, amplitude, search_time,
                                                 terminal_mask, warm)
from tether_hil.offline.metrics import orbits_to_terminal
from tether_hil.offline.trajectory import Trajectory, duration_text
from tether_rig.errors import ConfigError, SolverError
from tether_sim.model import LENGTH, THETA
from tether_sim.params import PlantConfig
from tether_sim.plant import NS_PER_S, Plant

__all__ = ['OptimalSettings', 'Solve', 'Transcription', 'OptimalResult', 'time_optimal',
           'terminal_mask', 'orbits_to_terminal', 'resimulate', 'check_claim',
           'profile_record', 'solve_eta', 'switches', 'at_limit_fraction', 'guesses']

ENERGY_HORIZON = 1.5  # energy objective without a horizon: this x the time-optimal N
BANG_PHASES = (0.0, math.pi, 0.5 * math.pi, 1.5 * math.pi)  # of the bang-bang guesses

Report = Callable[[str], None]


def guesses(tr: Transcription, steps: int) -> list[tuple[str, np.ndarray]]:
    """The ``settings.guesses`` initial profiles over ``steps`` periods (module doc)."""
    lo, hi = tr.band
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    t = np.arange(steps) * tr.period
    out = [('nominal', np.full(steps, tr.nominal))]
    for phase in BANG_PHASES:
        out.append((f'bang-bang {math.degrees(phase):.0f} deg',
                    mid - half * np.sign(np.sin(2.0 * tr.a1 * t + phase) + 1e-300)))
    rng = np.random.default_rng(tr.settings.seed)
    libration = 2.0 * math.pi / tr.a1 / tr.period  # periods per libration
    k = 0
    while len(out) < tr.settings.guesses:
        k += 1
        profile = np.empty(steps)
        i = 0
        while i < steps:
            run = max(1, int(rng.uniform(0.125, 0.5) * libration))
            profile[i:i + run] = rng.uniform(lo, hi)
            i += run
        out.append((f'random {k}', profile))
    return out[:tr.settings.guesses]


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
    # (with a hold, the claim asks it held from there to the end of the profile)
    claim_met: bool
    claim_detail: str

    @property
    def profile(self) -> np.ndarray:
        """The held tensions T_k [N] (negative: pulling)."""
        return self.best.tensions

    @property
    def steps(self) -> int:
        """N: the periods to the target claimed (the profile holds it ``hold_steps`` more)."""
        return self.best.steps

    @property
    def hold_steps(self) -> int:
        return self.best.tail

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
        period = self.plant.system.orbit_period
        claimed = traj.stamps_ns[self.steps] / NS_PER_S / period
        reach = self.profile[:self.steps]  # the structure is the reach's (a hold's tail is
        # one of many that keep the target)
        held = (None if self.reached_step is None or not self.hold_steps else
                math.degrees(float(np.max(amplitude(traj.states[self.reached_step:], self.a1)))))
        feasible = [g for g in self.spread if g.feasible]
        key = 'energy' if s.objective == 'energy' else 'terminal_amplitude_deg'
        values = [getattr(g, key) for g in feasible]
        return {
            'objective': s.objective, 'target_deg': s.target_deg,
            'terminal_in_plane': s.terminal_in_plane,
            'orbits_to_target': self.orbits_to_target,
            'claimed_orbits': claimed,
            'steps': self.steps, 'hold_orbits': s.hold, 'hold_steps': self.hold_steps,
            'hold_amplitude_max_deg': held,
            'claim_met': self.claim_met, 'claim': self.claim_detail,
            'final_amplitude_deg': math.degrees(float(amplitude(traj.states[-1:], self.a1)[0])),
            'theta_max_deg': float(np.max(theta)),
            'length_min_fraction': float(np.min(length)),
            'length_max_fraction': float(np.max(length)),
            'tension_min_N': float(np.min(pulls)), 'tension_max_N': float(np.max(pulls)),
            'switches_per_orbit': switches(reach, self.plant) / claimed,
            'at_band_limit_fraction': at_limit_fraction(reach, self.plant),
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


def check_claim(traj: Trajectory, plant: PlantConfig, settings: OptimalSettings, a1: float,
                hold_steps: int = 0) -> tuple[Optional[int], bool, str]:
    """(first state meeting the terminal condition, claim met, why) of a re-simulation of
    a profile claiming the target at N = its periods - ``hold_steps`` and, with a hold, the
    terminal condition from that first state to the end (at least ``hold_steps`` periods)."""
    inside = terminal_mask(traj.states, plant.system, settings, a1)
    hits = np.flatnonzero(inside)
    first = int(hits[0]) if hits.size else None
    steps = traj.commanded.size
    reach = steps - hold_steps
    theta_eq = plant.system.equilibrium_state()[THETA]
    theta = float(np.max(np.abs(traj.states[:, THETA] - theta_eq)))
    length = traj.states[:, LENGTH] / plant.system.nominal_length
    slack = 1.0 + CLAIM_RTOL
    problems = []
    if first is None:
        problems.append(f'the re-simulation never meets the terminal condition within the '
                        f'{steps} periods claimed (final A = '
                        f'{math.degrees(amplitude(traj.states[-1:], a1)[0]):.4g} deg)')
    elif first > reach:
        problems.append(f'the re-simulation first meets the terminal condition at step '
                        f'{first}, after the N = {reach} claimed')
    elif hold_steps and not inside[first:].all():
        left = first + int(np.flatnonzero(~inside[first:])[0])
        amp = math.degrees(amplitude(traj.states[left:left + 1], a1)[0])
        problems.append(f'the hold is lost: the re-simulation meets the terminal condition at '
                        f'step {first} and leaves it at step {left} (A {amp:.4g} deg), before '
                        f'the end of the hold at step {steps}')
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
    held = (f' and held to step {steps} ({steps - first} periods, {hold_steps} asked)'
            if hold_steps else '')
    return first, True, (f're-simulated by the plant: terminal condition met at step {first} '
                         f'of {reach}{held}, path constraints held')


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
    if terminal_mask(tr.x0[None, :], plant.system, settings, tr.a1)[0]:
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
        n = len(tensions) - tr.tail
        hold = f' + a hold of {tr.tail}' if tr.tail else ''
        say(f'{label}: solving at N = {n} ({tr.orbits(n):.3f} orbits){hold}, '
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
    best = search_time(tr, attempt) if (settings.objective == 'time'
                                        or settings.horizon_orbits is None) else None
    if settings.objective == 'time':
        profiles = guesses(tr, best.steps + tr.tail)
        for k, (label, tensions) in enumerate(profiles):
            attempt(f'guess {label}', tensions, into=spread, left=len(profiles) - k - 1)
        better = [g for g in spread if g.feasible and g.terminal_amplitude_deg
                  < (1.0 - MARGIN) * best.terminal_amplitude_deg]
        if better:
            best = min(better, key=lambda g: g.terminal_amplitude_deg)
            while best.steps > 2:
                lower = attempt('descend', *warm(best, best.steps - 1 + tr.tail, tr.nominal))
                if not lower.feasible:
                    break
                best = lower
    else:
        steps = (tr.steps_for(settings.horizon_orbits) if settings.horizon_orbits is not None
                 else math.ceil(ENERGY_HORIZON * best.steps))
        profiles = guesses(tr, steps + tr.tail)
        for k, (label, tensions) in enumerate(profiles):
            attempt(f'guess {label}', tensions, energy=True, into=spread,
                    left=len(profiles) - k - 1)
        feasible = [g for g in spread if g.feasible]
        if not feasible:
            raise SolverError(f'no guess reaches A <= {settings.target_deg:g} deg within '
                              f'{tr.orbits(steps):.3f} orbits under the constraints')
        best = min(feasible, key=lambda g: g.energy)
    traj = resimulate(plant, best.tensions)
    first, met, detail = check_claim(traj, plant, settings, tr.a1, best.tail)
    return OptimalResult(settings, plant, best, traj, tr.a1, tuple(search), tuple(spread),
                         time.perf_counter() - started, first, met, detail)


def solve_eta(done: Sequence[Solve], solves: int) -> str:
    """``solves`` more solves at the mean time of those ``done``, as ``42 s`` / ``3.5 min``."""
    return duration_text(solves * sum(s.seconds for s in done) / len(done))


PROFILE_SOURCE = 'tether-hil optimal'


def profile_record(result: OptimalResult) -> dict:
    """The bag's profile record (JSON values): the tensions, bit for bit, and what they are."""
    s = result.settings
    return {'source': PROFILE_SOURCE, 'objective': s.objective,
            'tensions_N': [float(t) for t in result.profile],
            'orbits_to_target': result.orbits_to_target, 'claim_met': result.claim_met,
            'steps': result.steps, 'hold_steps': result.hold_steps,
            'settings': {'target_deg': s.target_deg, 'terminal_in_plane': s.terminal_in_plane,
                         'theta_max_deg': s.theta_max_deg, 'length_min': s.length_min,
                         'length_max': s.length_max, 'hold_orbits': s.hold}}
