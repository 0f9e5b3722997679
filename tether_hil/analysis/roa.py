"""``tether-hil roa``: where each closed loop still converges, by vectorised Monte Carlo.

Initial offsets (:func:`sample_offsets`, seeded, so a run is reproducible): out-of-plane
amplitude A0 uniform in [0, max_phi], libration phase uniform, phi = A0 cos s, omega_phi =
-a1 A0 sin s; theta~, l~ / l* uniform in +-max_theta, +-max_length; omega_theta and v uniform
in +-Omega max_theta and +-Omega max_length l*. Every law runs every offset for M orbits on
:func:`tether_hil.offline.batch.run_batch` (the full model, the plant's clamp).

Verdict per trajectory (:func:`classify`), with A the amplitude sqrt(phi^2 + (omega_phi /
a1)^2) and "tail" the last orbit of the run:

* ``failed``: the run stopped at |phi| >= 85 deg (singular angles), l <= 0 or a non-finite
  state or tension (per trajectory, by mask: nothing of it reaches the other verdicts);
* ``converged``: it completed, max A over the tail <= max(ratio A0, floor), and max |theta~|
  and max |l~| / l* over the tail are within their tolerances: by default (ratio 0.9) the
  amplitude has lost 10 % and the in-plane motion has settled, so the trajectory is being
  drawn in, however slowly (an algebraic decay from large A0 is slow in time, not in ratio);
* ``not converged``: it completed but is not (yet) there: too slow or no decay, or it left
  the neighbourhood in-plane.

So the estimate is of the region from which the loop is seen converging within M orbits,
an inner estimate of the region of attraction.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from tether_controller.law import LawBank, derive
from tether_controller.params import ControllerConfig
from tether_hil.offline.batch import FAILURES, Batch, run_batch
from tether_hil.offline.engine import TASK_TRAJECTORIES, Engine, EngineSettings, Report, split
from tether_hil.offline.loop import steps_for_orbits
from tether_hil.offline.metrics import amplitude
from tether_rig.errors import ConfigError
from tether_sim.model import LENGTH, LENGTH_RATE, OMEGA_PHI, OMEGA_THETA, PHI, THETA
from tether_sim.params import PlantConfig

VERDICTS = ('converged', 'not converged', 'failed')
BIN_DEG = 5.0  # width of the A0 bins of the summary


@dataclass(frozen=True)
class RoaSettings:
    """Sampling box, horizon and convergence criterion."""

    samples: int = 2000
    orbits: float = 10.0
    seed: int = 1
    max_phi_deg: float = 60.0
    max_theta_deg: float = 20.0
    max_length: float = 0.1  # l~ / l*
    ratio: float = 0.9  # tail max A / A0
    floor_deg: float = 1.0  # final A below this counts as converged whatever A0
    theta_tol_deg: float = 5.0
    length_tol: float = 0.05  # |l~| / l*

    def __post_init__(self) -> None:
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) \
                or self.samples < 1:
            raise ConfigError(f'samples = {self.samples!r}: must be an integer >= 1')
        if not (math.isfinite(self.orbits) and self.orbits >= 1.0):
            raise ConfigError(f'orbits = {self.orbits!r}: must be >= 1 (the tail is one orbit)')
        if not 0.0 < self.max_phi_deg < 85.0:
            raise ConfigError(f'max_phi_deg = {self.max_phi_deg!r}: must be in (0, 85)')
        if not 0.0 <= self.max_theta_deg < 180.0:
            raise ConfigError(f'max_theta_deg = {self.max_theta_deg!r}: must be in [0, 180)')
        if not 0.0 <= self.max_length < 1.0:
            raise ConfigError(f'max_length = {self.max_length!r}: must be in [0, 1) (l > 0)')
        if not 0.0 < self.ratio < 1.0:
            raise ConfigError(f'ratio = {self.ratio!r}: must be in (0, 1)')
        for name in ('floor_deg', 'theta_tol_deg', 'length_tol'):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ConfigError(f'{name} = {getattr(self, name)!r}: must be > 0')


def sample_offsets(settings: RoaSettings, plant: PlantConfig, a1: float) -> np.ndarray:
    """(samples, 6) initial offsets, as the module docstring says."""
    rng = np.random.default_rng(settings.seed)
    n = settings.samples
    omega, ls = plant.system.orbit_rate, plant.system.nominal_length
    amp = rng.uniform(0.0, math.radians(settings.max_phi_deg), n)
    phase = rng.uniform(0.0, 2.0 * math.pi, n)
    th, dl = math.radians(settings.max_theta_deg), settings.max_length * ls
    out = np.empty((n, 6))
    out[:, PHI] = amp * np.cos(phase)
    out[:, OMEGA_PHI] = -a1 * amp * np.sin(phase)
    out[:, THETA] = rng.uniform(-th, th, n)
    out[:, OMEGA_THETA] = rng.uniform(-omega * th, omega * th, n)
    out[:, LENGTH] = rng.uniform(-dl, dl, n)
    out[:, LENGTH_RATE] = rng.uniform(-omega * dl, omega * dl, n)
    return out


def classify(batch: Batch, settings: RoaSettings, nominal_length: float) -> np.ndarray:
    """Index into VERDICTS per trajectory (see the module docstring)."""
    a0 = batch.amplitude[:, 0]
    done = batch.completed
    # the tail maxima of a failed row are never read: the masks below exclude it first
    close = np.zeros(done.shape, dtype=bool)
    close[done] = ((batch.tail_amplitude_max[done]
                    <= np.maximum(settings.ratio * a0[done], math.radians(settings.floor_deg)))
                   & (batch.tail_theta_max[done] <= math.radians(settings.theta_tol_deg))
                   & (batch.tail_length_max[done] <= settings.length_tol * nominal_length))
    return np.where(~done, 2, np.where(close, 0, 1))


def _run_chunk(plant: PlantConfig, configs: Sequence[ControllerConfig], offsets: np.ndarray,
               steps: int, tail: int) -> Batch:
    """One worker's share: every law on ``offsets`` (derived here: laws are deterministic)."""
    laws = [derive(c) for c in configs]
    k = offsets.shape[0]
    return run_batch(plant, LawBank(laws, np.repeat(np.arange(len(laws)), k)),
                     np.tile(offsets, (len(laws), 1)), steps, sample_every=steps,
                     tail_steps=tail)


@dataclass(frozen=True)
class RoaResult:
    settings: RoaSettings
    names: tuple[str, ...]
    offsets: np.ndarray  # (n, 6)
    verdict: np.ndarray  # (laws, n) index into VERDICTS
    failure: np.ndarray  # (laws, n) index into FAILURES
    wall_s: float
    steps: int
    jobs: int  # worker processes (1: in this process)

    @property
    def trajectories(self) -> int:
        return self.verdict.size

    def summary(self, a1: float) -> dict:
        """Per law: verdict fractions, A0 radius, per-bin converged fraction; throughput."""
        a0 = np.degrees(amplitude(self.offsets, a1))
        edges = np.arange(0.0, self.settings.max_phi_deg + BIN_DEG, BIN_DEG)
        index = np.clip(np.digitize(a0, edges) - 1, 0, edges.size - 2)
        laws = {}
        for name, verdict, failure in zip(self.names, self.verdict, self.failure):
            fractions = [float(np.mean(verdict[index == b] == 0)) if np.any(index == b)
                         else None for b in range(edges.size - 1)]
            radius = 0.0
            for b, f in enumerate(fractions):
                if f is None or f < 0.9:
                    break
                radius = float(edges[b + 1])
            laws[name] = {
                **{v: float(np.mean(verdict == i)) for i, v in enumerate(VERDICTS)},
                'failures': {FAILURES[i]: int(np.sum(failure == i))
                             for i in np.unique(failure[verdict == 2])},
                'radius_deg': radius,
                'converged_by_bin': fractions,
            }
        return {'samples': self.settings.samples, 'orbits': self.settings.orbits,
                'seed': self.settings.seed, 'bin_edges_deg': edges.tolist(), 'laws': laws,
                'trajectories': self.trajectories, 'steps': self.steps, 'jobs': self.jobs,
                'wall_s': self.wall_s,
                'trajectory_steps_per_s': self.trajectories * self.steps / self.wall_s}


def estimate(plant: PlantConfig, configs: dict[str, ControllerConfig], settings: RoaSettings,
             engine: Optional[Engine] = None, progress: Optional[Report] = None) -> RoaResult:
    """Run every law on the same sampled offsets, in tasks of about TASK_TRAJECTORIES
    trajectories (every law on a share of the offsets) on ``engine`` (default: in this
    process), ``progress(done, total)`` as tasks complete; the split depends on the sample
    count alone, so the result does not depend on the engine."""
    engine = engine or Engine(EngineSettings())
    names = tuple(configs)
    a1 = derive(next(iter(configs.values()))).a1
    offsets = sample_offsets(settings, plant, a1)
    steps = steps_for_orbits(plant, settings.orbits)
    tail = steps_for_orbits(plant, 1.0)
    chunks = split(settings.samples, max(1, TASK_TRAJECTORIES // len(names)))
    start = time.monotonic()
    parts = engine.run(_run_chunk, [(plant, list(configs.values()), offsets[c], steps, tail)
                                    for c in chunks], progress)
    wall = time.monotonic() - start
    verdict = np.empty((len(names), settings.samples), dtype=int)
    failure = np.empty_like(verdict)
    for c, part in zip(chunks, parts):
        v = classify(part, settings, plant.system.nominal_length).reshape(len(names), c.size)
        verdict[:, c] = v
        failure[:, c] = part.failure.reshape(len(names), c.size)
    return RoaResult(settings, names, offsets, verdict, failure, wall, steps, engine.workers)
