"""Law ``mpc`` (issue 26): the time-optimal problem re-solved over a shrinking horizon from
the measured state.

At the first state the planner searches the time-optimal horizon N* (the search of
``tether-hil optimal``, :func:`tether_controller.law.transcription.search_time`, one guess)
to the amplitude ``mpc_target_deg`` with the in-plane motion in ``mpc_box_fraction`` of the
terminal box (margins inside the box: the linear law that takes over at the arrival then
settles the state in it sooner). Every ``mpc_replan_periods`` control periods until the
arrival it solves that NLP again from the measured state over the horizon left (the
arrival step kept: a shrinking horizon), warm-started from the plan in force shifted to
the present (its states, tensions and IPOPT's multipliers, ``WARM_OPTIONS``), and applies
the plan in between; a re-solve that does not converge keeps the plan in force. Past the plan's end
(and when no plan could be made) the law is the linear law of eq. (7) at
``closed_loop_poles`` (default: pump's settling poles). Every command is clipped to the
band; a non-finite or implausible state gets the fail-safe nominal tension
(:func:`tether_controller.safe.safe_command`) and starts no solve.

The planner has memory (the plan), unlike every other law: the node, ``simulate`` and
``bag check`` all run one :class:`MpcPlanner` over the states in order, so the same states
give the same commands bit for bit (IPOPT single-threaded, MUMPS, same inputs, one
machine).
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Optional, Sequence

import numpy as np

from tether_controller.law.tension_law import TensionLaw
from tether_controller.law.transcription import (SOLVED, OptimalSettings, Solve,
                                                 Transcription, search_time)
from tether_controller.safe import Command, safe_command
from tether_rig.errors import SolverError
from tether_sim.model import check_state
from tether_sim.params import PlantConfig

NS_PER_S = 1_000_000_000
MIN_LEFT = 2  # a re-solve needs this many periods left to the arrival


@dataclass
class MpcStats:
    """What the planner did (``/diagnostics``, the run summary, the bench)."""

    plans: int = 0  # solves whose plan was taken (the first search included)
    rejected: int = 0  # solves that did not converge (the previous plan kept)
    fallbacks: int = 0  # realtime: commands from the last plan while a solve was late
    search_seconds: float = 0.0  # wall time of the first search
    solve_seconds: list = field(default_factory=list)  # of each re-solve [s]
    horizon_steps: Optional[int] = None  # N* of the first search


class MpcPlanner:
    """Law mpc's state: the plan in force, the step it started at, and the arrival step."""

    def __init__(self, law: TensionLaw) -> None:
        cfg = law.config
        self.law = law  # the station-keeping linear law (when no plan is in force)
        self.settings = cfg.mpc
        self.period_ns = round(cfg.control_period * NS_PER_S)
        plant = PlantConfig(system=cfg.system, limits=cfg.limits,
                            control_period=cfg.control_period)
        self.problem = OptimalSettings(target_deg=self.settings.target_deg, guesses=1,
                                       max_orbits=self.settings.max_orbits,
                                       terminal_box=self.settings.box_fraction)
        self.search = Transcription(plant, self.problem)  # IPOPT's iterations as optimal's
        self.transcription = Transcription(plant, replace(self.problem,
                                                          max_iter=self.settings.max_iter))
        self.band = self.transcription.band
        # (the plan, the step of its first tension, counted from the first state): one
        # assignment, so a realtime tick never reads a plan with another plan's start
        self.in_force: tuple[Optional[Solve], int] = (None, 0)
        self.first_ns: Optional[int] = None  # stamp of the first state
        self.arrival: Optional[int] = None  # step at which the first plan reaches the box
        self.solved_step: Optional[int] = None  # the step of the latest solve
        self.stats = MpcStats()

    def step_of(self, stamp_ns: int) -> int:
        """The step index of a state's stamp (the first state's is 0)."""
        if self.first_ns is None:
            self.first_ns = stamp_ns
        return (stamp_ns - self.first_ns) // self.period_ns

    def due(self, step: int) -> bool:
        """Whether a solve is due at ``step``: the first state, then every
        ``replan_periods`` while at least ``MIN_LEFT`` periods are left to the arrival (if
        the first search found a horizon); never twice for one step (a state re-sent while
        its solve ran gets the plan that solve made)."""
        if step == self.solved_step:
            return False
        if step == 0:
            return self.arrival is None
        return self.arrival is not None and step % self.settings.replan_periods == 0 \
            and self.arrival - step >= MIN_LEFT

    def command(self, stamp_ns: int, state: Sequence[float]) -> Command:
        """The answer to a state (lockstep: the solve, if due, first)."""
        step = self.step_of(stamp_ns)
        try:
            check_state(state, 'state')
        except ValueError:
            return safe_command(self.law, state)  # the fail-safe, and its reason
        if self.due(step):
            self.replan(step, state)
        return self.planned(step, state)

    def planned(self, step: int, state: Sequence[float]) -> Command:
        """The plan's tension for ``step``, clipped to the band; past it, the linear law."""
        plan, start = self.in_force
        k = step - start
        if plan is None or not 0 <= k < plan.steps:
            return safe_command(self.law, state)
        asked = float(plan.tensions[k])
        tension = min(self.band[1], max(self.band[0], asked))
        return Command(tension, tension != asked, None)

    def replan(self, step: int, state: Sequence[float]) -> None:
        """Solve from ``state`` at ``step`` and put the plan in force if it converged: the
        first search, else the re-solve over the horizon left to the arrival, warm-started
        from the plan in force shifted to ``step``."""
        x0 = np.asarray(state, dtype=float)
        plan, plan_step = self.in_force
        self.solved_step = step
        start = time.perf_counter()
        if plan is None:
            tr = self.search.from_state(x0)
            try:
                sol = search_time(tr, lambda label, tensions, nodes=None, left=None:
                                  tr.solve(label, tensions, nodes))
            except (ValueError, ArithmeticError, RuntimeError, SolverError):
                sol = None  # no horizon reaches the target: the linear law holds
            self.stats.search_seconds = time.perf_counter() - start
            if sol is None or not sol.feasible:
                self.stats.rejected += 1
                return
            self.arrival, self.stats.horizon_steps = step + sol.steps, sol.steps
            self.take(step, sol)
            return
        tr = self.transcription.from_state(x0)
        tensions, nodes, duals = shifted(plan, step - plan_step)
        nodes[:, 0] = tr.x0 / tr.scale
        try:
            sol = tr.solve('mpc', tensions, nodes, duals=duals)
        except (ValueError, ArithmeticError, RuntimeError):
            sol = None
        self.stats.solve_seconds.append(time.perf_counter() - start)
        if sol is None or sol.status not in SOLVED or not np.isfinite(sol.tensions).all():
            self.stats.rejected += 1
            return
        self.take(step, sol)

    def take(self, step: int, sol: Solve) -> None:
        self.in_force = (sol, step)
        self.stats.plans += 1

    def summary(self) -> dict:
        """The planner's figures (JSON-ready)."""
        times = np.array(self.stats.solve_seconds)
        return {'mpc_plans': self.stats.plans, 'mpc_rejected': self.stats.rejected,
                'mpc_fallbacks': self.stats.fallbacks,
                'mpc_horizon_steps': self.stats.horizon_steps,
                'mpc_search_seconds': self.stats.search_seconds,
                'mpc_solve_seconds_median': float(np.median(times)) if times.size else None,
                'mpc_solve_seconds_p99': (float(np.percentile(times, 99)) if times.size
                                          else None)}


def shifted(plan: Solve, shift: int
            ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """The plan from its period ``shift`` on: tensions, scaled nodes and IPOPT's
    multipliers in the NLP's layout (states node by node, then tensions; the defects)."""
    n = plan.steps
    lam_x, lam_g = plan.duals
    lam_z = lam_x[:6 * (n + 1)].reshape((6, n + 1), order='F')[:, shift:]
    lam_u = lam_x[6 * (n + 1):][shift:]
    lam_d = lam_g[:6 * n].reshape((6, n), order='F')[:, shift:]
    return (plan.tensions[shift:].copy(), plan.nodes[:, shift:].copy(),
            (np.concatenate([lam_z.ravel(order='F'), lam_u]), lam_d.ravel(order='F')))


class RealtimePlanner:
    """Law mpc on a realtime controller: each solve runs in a thread of its own (IPOPT
    releases the GIL) while the ticks go on answering from the plan in force; an answer
    given while a solve started at an earlier step is still running is a fallback to the
    last plan's next value (``MpcStats.fallbacks``), and a solve due while one runs waits
    for the next due step."""

    def __init__(self, planner: MpcPlanner) -> None:
        self.planner = planner
        self.stats = planner.stats
        self._thread: Optional[threading.Thread] = None
        self._started = 0  # step of the running solve

    def command(self, stamp_ns: int, state: Sequence[float]) -> Command:
        p = self.planner
        step = p.step_of(stamp_ns)
        try:
            check_state(state, 'state')
        except ValueError:
            return safe_command(p.law, state)
        running = self._thread is not None and self._thread.is_alive()
        if running and step > self._started:
            self.stats.fallbacks += 1
        elif not running and p.due(step):
            self._started = step
            self._thread = threading.Thread(target=p.replan, args=(step, tuple(state)),
                                            name='mpc-solve', daemon=True)
            self._thread.start()
        return p.planned(step, state)


Answer = Callable[[int, Sequence[float]], Command]


def answerer(law: TensionLaw) -> Answer:
    """``answer(stamp_ns, state)``: law mpc's planner (one per run: it has memory), any
    other law's :func:`tether_controller.safe.safe_command`."""
    if law.config.law != 'mpc':
        return lambda stamp_ns, state: safe_command(law, state)
    return MpcPlanner(law).command


def controller_answer(law: TensionLaw, mode: str) -> Answer:
    """The controller node's answer: :func:`answerer`, law mpc in realtime mode through
    :class:`RealtimePlanner`."""
    if law.config.law == 'mpc' and mode == 'realtime':
        return RealtimePlanner(MpcPlanner(law)).command
    return answerer(law)


def mpc_values(answer: Answer) -> dict:
    """The ``/diagnostics`` values of law mpc's planner behind ``answer`` (empty for the
    other laws)."""
    owner = getattr(answer, '__self__', None)
    if not isinstance(owner, (MpcPlanner, RealtimePlanner)):
        return {}
    stats = owner.stats
    last = stats.solve_seconds[-1] if stats.solve_seconds else None
    return {'mpc_plans': stats.plans, 'mpc_rejected': stats.rejected,
            'mpc_fallbacks': stats.fallbacks, 'mpc_search_s': f'{stats.search_seconds:.3f}',
            'mpc_last_solve_s': '' if last is None else f'{last:.3f}'}
