"""``tether-hil tune``: the fastest centre-manifold law that keeps its promises on the full model.

The law family (eq. 24's free parameters and eq. 7's poles) is searched for the largest
decay_per_orbit D (the slope of 1/A^2 that lambda predicts, eq. 18, which sets n_bar):

* candidates: closed-loop poles = the starting poles x each of ``pole_scales``, m_bar =
  each of ``m_steps`` x m*, p_bar = each of ``p_steps`` x p*, with m* = |n0| a1 [s/rad] and
  p* = |n0| l* [m s^2/rad^2] for the starting n_bar n0: the sizes at which the m_bar and
  p_bar terms of the manifold move theta~ and l~ / l* as much as n0's term does;
* feasible (every test offset, :func:`probe_offsets`): the run completes, no command is
  clamped (the tension stays in its band), and the slope of 1/A^2 fitted over orbits
  [settle, orbits] (after the in-plane transient) is within ``DECAY_RTOL`` of D;
* per candidate, D first on the grid ``D_GRID`` x D_start (feasibility is not monotone in D:
  m_bar and p_bar add higher-order terms that matter most when lambda is small), then by
  bisection in log D between its largest feasible grid value and the next one; all
  candidates at once in one :func:`tether_hil.offline.batch.run_batch` per round, dropping those
  whose upper bracket falls below the best lower bracket.

The winner is confirmed with the scalar :func:`tether_hil.offline.loop.simulate` (the nodes'
code path) before it is written as a params file in the layout of config/default.yaml.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from tether_controller.law import LawBank, TensionLaw, derive
from tether_controller.params import ControllerConfig, load_controller_config
from tether_hil.analysis.replay.checks import DECAY_RTOL
from tether_hil.offline.batch import Batch, run_batch
from tether_hil.offline.engine import TASK_TRAJECTORIES, Engine, EngineSettings, Report, split
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import fitted_decay_per_orbit, fitted_slope, summarize
from tether_rig.errors import ConfigError, SolverError
from tether_rig.names import CONTROLLER_NODE
from tether_rig.params import params_file_text, read_params_file
from tether_rig.sections import node_section, normalised
from tether_sim.model import LENGTH, OMEGA_PHI, PHI, STATE_NAMES, THETA
from tether_sim.params import PlantConfig, load_plant_config

POLE_SCALES = (1.0, 1.5, 2.0)
M_STEPS = (-0.5, 0.0, 0.5)
P_STEPS = (-2.0, -1.0, 0.0, 1.0, 2.0, 4.0)
D_GRID = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)  # x D_start
TOLERANCE = 1.05  # stop when hi / lo <= this


@dataclass(frozen=True)
class TuneSettings:
    """What the search varies and how it judges a candidate."""

    max_offset_deg: float  # A: out-of-plane offsets up to it
    offset_fractions: tuple[float, ...] = (0.25, 0.5, 1.0)  # of A
    in_plane_deg: float = 2.0  # theta~ added in the second IC of each offset
    length_fraction: float = 0.01  # l~ / l* added with it
    orbits: float = 3.0  # per run
    settle_orbits: float = 1.0  # fit 1/A^2 from here on
    pole_scales: tuple[float, ...] = POLE_SCALES
    m_steps: tuple[float, ...] = M_STEPS
    p_steps: tuple[float, ...] = P_STEPS
    tolerance: float = TOLERANCE

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_offset_deg) and 0.0 < self.max_offset_deg < 85.0):
            raise ConfigError(f'max_offset_deg = {self.max_offset_deg!r}: must be in (0, 85)')
        if not self.offset_fractions or any(not 0.0 < f <= 1.0 for f in self.offset_fractions):
            raise ConfigError(f'offset_fractions = {list(self.offset_fractions)!r}: each must '
                              'be in (0, 1]')
        for name in ('in_plane_deg', 'length_fraction'):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f'{name} = {getattr(self, name)!r}: must be finite')
        if not 0.0 <= self.settle_orbits < self.orbits:
            raise ConfigError(f'settle_orbits = {self.settle_orbits!r}: must be in '
                              f'[0, orbits = {self.orbits!r})')
        if not self.pole_scales or any(not (math.isfinite(s) and s > 0.0)
                                       for s in self.pole_scales):
            raise ConfigError(f'pole_scales = {list(self.pole_scales)!r}: must be > 0')
        for name in ('m_steps', 'p_steps'):
            if not getattr(self, name) or not all(map(math.isfinite, getattr(self, name))):
                raise ConfigError(f'{name} = {list(getattr(self, name))!r}: must be finite '
                                  'numbers, at least one')
        if not self.tolerance > 1.0:
            raise ConfigError(f'tolerance = {self.tolerance!r}: must be > 1 (a ratio hi / lo)')


def probe_offsets(settings: TuneSettings, nominal_length: float) -> list[tuple[str, tuple]]:
    """(label, initial_offset) pairs: each phi offset alone and with the in-plane offsets."""
    out = []
    for f in settings.offset_fractions:
        phi = math.radians(f * settings.max_offset_deg)
        alone = [0.0] * len(STATE_NAMES)
        alone[PHI] = phi
        both = list(alone)
        both[THETA] = math.radians(settings.in_plane_deg)
        both[LENGTH] = settings.length_fraction * nominal_length
        out.append((f'phi {math.degrees(phi):g} deg', tuple(alone)))
        out.append((f'phi {math.degrees(phi):g} deg, theta {settings.in_plane_deg:g} deg, '
                    f'l {100.0 * settings.length_fraction:+g} %', tuple(both)))
    return out


@dataclass(frozen=True)
class Verdict:
    """How one law did on the test offsets (batch runs)."""

    feasible: bool
    reason: str  # why not, or 'ok'
    fitted_over_predicted: tuple[float, ...]  # per offset (NaN if the run failed)
    tension_range_N: tuple[float, float]  # applied -T over all offsets


def run_laws(laws: Sequence[TensionLaw], plant: PlantConfig, offsets: np.ndarray,
             steps: int) -> Batch:
    """One task of :func:`judge`: every law on every offset (law-major rows)."""
    k = offsets.shape[0]
    return run_batch(plant, LawBank(laws, np.repeat(np.arange(len(laws)), k)),
                     np.tile(offsets, (len(laws), 1)), steps)


def judge(laws: Sequence[TensionLaw], plant: PlantConfig, settings: TuneSettings,
          offsets: Sequence[tuple], engine: Optional[Engine] = None,
          report: Optional[Report] = None) -> list[Verdict]:
    """Run every law on every offset, in tasks of about TASK_TRAJECTORIES trajectories on
    ``engine`` (default: in this process), and judge each law."""
    k = len(offsets)
    steps = steps_for_orbits(plant, settings.orbits)
    chunks = split(len(laws), max(1, TASK_TRAJECTORIES // k))
    batches = (engine or Engine(EngineSettings())).run(
        run_laws, [([laws[i] for i in c], plant, np.array(offsets), steps) for c in chunks],
        report)
    return [_verdict(batch, j, k, law, settings)
            for c, batch in zip(chunks, batches) for j, law in enumerate(laws[i] for i in c)]


def _verdict(batch: Batch, j: int, k: int, law: TensionLaw, settings: TuneSettings) -> Verdict:
    """Law ``j`` of ``batch``, on its rows j k .. (j + 1) k."""
    rows = slice(j * k, (j + 1) * k)
    done = batch.completed[rows]
    ratios = tuple(fitted_slope(batch.sample_orbits, batch.amplitude[r],
                                settings.settle_orbits) / law.predicted_decay_per_orbit
                   if ok else math.nan
                   for r, ok in zip(range(j * k, (j + 1) * k), done))
    tension = (float(batch.tension_min[rows].min()), float(batch.tension_max[rows].max()))
    if not done.all():
        reason = 'a run reached a singular state'
    elif batch.clamped_steps[rows].any():
        reason = f'clamped ({int(batch.clamped_steps[rows].sum())} commands)'
    elif max(abs(r - 1.0) for r in ratios) > DECAY_RTOL:
        reason = (f'fitted decay {min(ratios):.3f}..{max(ratios):.3f} x predicted, '
                  f'beyond {DECAY_RTOL:.0%}')
    else:
        reason = 'ok'
    return Verdict(reason == 'ok', reason, ratios, tension)


@dataclass
class _Candidate:
    config: ControllerConfig  # without decay_per_orbit
    lo: float  # largest D known feasible
    hi: float  # smallest D known infeasible (assumed for the initial bracket)
    verdict: Optional[Verdict] = None  # at lo


@dataclass(frozen=True)
class TuneResult:
    settings: TuneSettings
    offsets: list  # (label, offset)
    start: TensionLaw
    start_verdict: Verdict
    best: TensionLaw
    best_verdict: Verdict
    confirmed: list  # per offset: simulate + summarize of the winner (scalar runs)
    candidates: int
    rounds: int

    @property
    def gain(self) -> float:
        """Predicted decay of the tuned law over the starting law's."""
        return self.best.predicted_decay_per_orbit / self.start.predicted_decay_per_orbit

    @property
    def at_ceiling(self) -> bool:
        """Whether the tuned decay is the top of the searched range (``D_GRID[-1]`` x the
        starting D): a faster law may keep the constraints too."""
        return self.gain >= D_GRID[-1] * (1.0 - 1e-9)


def candidate_configs(start: ControllerConfig, n0: float, a1: float,
                      settings: TuneSettings) -> list[ControllerConfig]:
    """The grid of (poles, m_bar, p_bar), centre_manifold law, D unset."""
    base = start.with_law('centre_manifold', gains=None, n_bar=None, decay_per_orbit=None)
    m_star, p_star = abs(n0) * a1, abs(n0) * start.system.nominal_length
    return [dataclasses.replace(base, closed_loop_poles=tuple(s * p for p in base.poles),
                                m_bar=m * m_star, p_bar=p * p_star)
            for s, m, p in itertools.product(settings.pole_scales, settings.m_steps,
                                             settings.p_steps)]


def tune(plant: PlantConfig, start: ControllerConfig, settings: TuneSettings,
         report: Callable[[str], None] = lambda line: None,
         progress_for: Callable[[str], Optional[Report]] = lambda label: None,
         engine: Optional[Engine] = None) -> TuneResult:
    """Search as the module docstring says, from ``start`` (a centre_manifold config),
    each round's batch on ``engine`` (default: in this process), ``progress_for(label)``
    reporting its tasks; RuntimeError if no candidate is feasible."""
    if start.law != 'centre_manifold':
        raise ConfigError(f'tune starts from a centre_manifold law, not {start.law!r}')
    offsets = probe_offsets(settings, plant.system.nominal_length)
    shifts = [o for _, o in offsets]
    start_law = derive(start)
    d_start = start_law.predicted_decay_per_orbit
    grid = candidate_configs(start, start_law.n_bar, start_law.a1, settings)
    ds = [f * d_start for f in D_GRID]
    report(f'{len(grid)} candidates x {len(offsets)} offsets, {settings.orbits:g} orbits '
           f'each; D on {ds[0]:.4g}..{ds[-1]:.4g} rad^-2/orbit, then bisection')

    def law_at(c: _Candidate, d: float) -> TensionLaw:
        return derive(dataclasses.replace(c.config, decay_per_orbit=d))

    # round 0: the starting law, and every candidate at every grid value
    cands = [_Candidate(c, math.nan, math.nan) for c in grid]
    laws = [start_law] + [law_at(c, d) for c in cands for d in ds]
    verdicts = judge(laws, plant, settings, shifts, engine, progress_for('tune round 0'))
    start_verdict = verdicts[0]
    for i, c in enumerate(cands):
        row = verdicts[1 + i * len(ds):1 + (i + 1) * len(ds)]
        ok = [j for j, v in enumerate(row) if v.feasible]
        if ok:
            j = ok[-1]
            c.lo, c.verdict = ds[j], row[j]
            c.hi = ds[j + 1] if j + 1 < len(ds) else ds[j]  # the top: not searched beyond
    live = [c for c in cands if c.verdict is not None]
    report(f'round 0: starting law {"meets" if start_verdict.feasible else "misses"} the '
           f'constraints ({start_verdict.reason}); {len(live)} of {len(cands)} candidates '
           'feasible somewhere on the grid')
    if not live:
        raise SolverError('no candidate keeps its tension in the band and its decay '
                          f'within {DECAY_RTOL:.0%} of the prediction for D in '
                          f'{ds[0]:.4g}..{ds[-1]:.4g} rad^-2/orbit; try a smaller '
                          '--max-offset-deg')
    rounds = 0
    while True:
        best_lo = max(c.lo for c in live)
        live = [c for c in live if c.hi >= best_lo]
        open_ = [c for c in live if c.hi / c.lo > settings.tolerance]
        if not open_:
            break
        rounds += 1
        mids = [math.sqrt(c.lo * c.hi) for c in open_]
        verdicts = judge([law_at(c, d) for c, d in zip(open_, mids)], plant, settings, shifts,
                         engine, progress_for(f'tune round {rounds}'))
        for c, d, v in zip(open_, mids, verdicts):
            if v.feasible:
                c.lo, c.verdict = d, v
            else:
                c.hi = d
        report(f'round {rounds}: {len(open_)} candidates bisected, best D so far '
               f'{max(c.lo for c in live):.4g} rad^-2/orbit')
    winner = max(live, key=lambda c: c.lo)
    best = law_at(winner, winner.lo)
    confirmed = confirm(plant, best, settings, offsets)
    return TuneResult(settings, offsets, start_law, start_verdict, best, winner.verdict,
                      confirmed, len(cands), rounds)


def confirm(plant: PlantConfig, law: TensionLaw, settings: TuneSettings,
            offsets: Sequence[tuple[str, tuple]]) -> list[dict]:
    """The winner's runs again with the scalar simulator; RuntimeError if one fails."""
    out = []
    for label, offset in offsets:
        config = dataclasses.replace(plant, initial_offset=offset)
        traj = simulate(config, law, steps_for_orbits(config, settings.orbits))
        summary = summarize(traj, law)
        fitted = fitted_decay_per_orbit(traj.stamps_ns, traj.states, law.a1,
                                        plant.system.orbit_period, settings.settle_orbits)
        ratio = fitted / law.predicted_decay_per_orbit
        if traj.clamped.any() or abs(ratio - 1.0) > DECAY_RTOL:
            raise SolverError(f'the scalar run from {label} does not confirm the batch '
                              f'verdict (clamped {int(traj.clamped.sum())}, decay ratio '
                              f'{ratio:.4f})')
        out.append({'offset': label, 'fitted_over_predicted': ratio,
                    'tension_min_N': summary['tension_min_N'],
                    'tension_max_N': summary['tension_max_N'],
                    'final_amplitude_deg': summary['final_amplitude_deg']})
    return out


def tuned_values(law: TensionLaw) -> dict:
    """The tether_controller section of the tuned params file."""
    c = law.config
    return {'law': 'centre_manifold', 'closed_loop_poles': [float(p) for p in c.poles],
            'm_bar': float(c.m_bar), 'p_bar': float(c.p_bar),
            'decay_per_orbit': float(c.decay_per_orbit)}


def write_params(source: Path, result: TuneResult, path: Path, command: str,
                 label: Optional[str] = None) -> None:
    """``source`` (named ``label`` in the header, default its path) with its
    tether_controller section replaced by the tuned law."""
    sections = read_params_file(source)
    for name in [s for s in sections if normalised(s).rsplit('/', 1)[-1] == CONTROLLER_NODE]:
        del sections[name]  # every controller section, whatever namespace it names
    sections[node_section(CONTROLLER_NODE)] = tuned_values(result.best)
    s = result.settings
    header = [
        f'# tether_hil params tuned by: {command}',
        f'# from {label or source}: the fastest centre-manifold law found whose runs from phi up '
        f'to {s.max_offset_deg:g} deg',
        f'# (alone and with theta {s.in_plane_deg:g} deg, l {100 * s.length_fraction:+g} %) '
        f'keep the tension in its band and decay',
        f'# within {DECAY_RTOL:.0%} of the prediction ({s.orbits:g}-orbit runs, fit from orbit '
        f'{s.settle_orbits:g}). Predicted decay {result.best.predicted_decay_per_orbit:.4g} '
        f'rad^-2/orbit,',
        f'# {result.gain:.3g} x the starting {result.start.predicted_decay_per_orbit:.4g}.',
    ] + ([f'# That is the top of the searched range ({D_GRID[-1]:g} x the starting decay): '
          'tune again from this file to search beyond it.'] if result.at_ceiling else [])
    path.write_text('\n'.join(header) + '\n' + params_file_text(sections))


def centre_manifold_of(config: ControllerConfig) -> ControllerConfig:
    """The centre-manifold law tune starts from: ``config`` itself, or its variant."""
    return config if config.law == 'centre_manifold' else config.with_law('centre_manifold')


def tuned_or_tune(params_file: Path, tuned_file: Optional[Path],
                  report: Callable[[str], None] = lambda line: None,
                  progress_for: Callable[[str], Optional[Report]] = lambda label: None,
                  engine: Optional[Engine] = None) -> ControllerConfig:
    """The tuned law: from ``tuned_file``, else tuned here up to the params file's phi
    offset (ConfigError when it has none)."""
    if tuned_file is not None:
        tuned = load_controller_config(tuned_file)
        derive(tuned)
        return tuned
    start = load_controller_config(params_file)
    plant = load_plant_config(params_file)
    offset = math.degrees(math.hypot(plant.initial_offset[PHI],
                                     plant.initial_offset[OMEGA_PHI] / derive(start).a1))
    if not offset > 0.0:
        raise ConfigError('the params file starts with no out-of-plane offset to tune for; '
                          'pass --tuned FILE')
    report(f'tuning for offsets up to {offset:.3g} deg (pass --tuned FILE to skip)')
    return tune(plant, centre_manifold_of(start), TuneSettings(max_offset_deg=offset), report,
                progress_for, engine).best.config
