"""Running a campaign: tasks of :data:`CHUNK_SAMPLES` samples through
:func:`tether_hil.offline.engine.run_tasks` (:func:`run_chunk`, on
:func:`tether_hil.offline.batch.run_batch`: each row's own system and law, derived for it as the
rig's one params file configures both nodes, or with ``model_error`` for the base case's
physics, and its faults through the plant's own :class:`tether_sim.faults.FaultBank`).

Outcome per row (:func:`judge`): ``failed`` (the run stopped: singular phi, l <= 0, a
non-finite state, or a law that cannot be derived for the sampled system), ``converged``
(the out-of-plane amplitude falls to the target and stays there to the end, and the in-plane
maxima over the whole run stay within the target's bounds), else ``not converged``, each
with its reason. Orbits to target: from when A stays below the target, sampled every
:data:`SAMPLES_PER_ORBIT`-th of an orbit.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence

import numpy as np

from tether_controller.law import LawBank, derive
from tether_controller.params import ControllerConfig
from tether_hil.analysis.campaign.sample import sample, sample_plants
from tether_hil.analysis.campaign.spec import Campaign, Target
from tether_hil.offline.batch import FAILURES, run_batch
from tether_hil.offline.engine import EngineSettings, Report, run_tasks
from tether_hil.offline.metrics import measured_system, orbits_to
from tether_rig.errors import TetherHilError
from tether_sim.integrator import substeps_for
from tether_sim.model import OMEGA_PHI, PHI
from tether_sim.params import PlantConfig

CHUNK_SAMPLES = 512  # most samples per task (each runs under every law): numpy's cost per
# step and call is paid per task, so tasks are large, and at least two when there is work
SAMPLES_PER_ORBIT = 100  # amplitude samples an orbit: the resolution of orbits to target


LAW_REFUSED = 'law refused'


@dataclass(frozen=True)
class ChunkResult:
    """Per row of a chunk (sample-major: row = sample x laws + law), see :func:`run_chunk`."""

    failed_at: np.ndarray  # step whose result failed, -1: completed, -2: law refused
    failure: np.ndarray  # FAILURES index, or -1
    refusal: tuple[str, ...]  # why the law was refused ('' when derived)
    orbits_to_target: np.ndarray  # NaN: never reached for good
    initial_amplitude_deg: np.ndarray
    final_amplitude_deg: np.ndarray
    tension_min_N: np.ndarray  # applied -T
    tension_max_N: np.ndarray
    clamped_fraction: np.ndarray
    theta_max_deg: np.ndarray  # max |theta~| over the run
    length_max_m: np.ndarray  # max |l - l*| over the run
    orbit_period_s: np.ndarray


def _law_for(config: ControllerConfig, system) -> tuple[Optional[Any], str]:
    try:
        return derive(dataclasses.replace(config, system=system)), ''
    except TetherHilError as err:
        return None, str(err)


def run_chunk(plants: Sequence[PlantConfig], controllers: Sequence[ControllerConfig],
              steps: int, target_deg: float, model_error: bool = False) -> ChunkResult:
    """Every plant under every law (a task of the campaign): one :func:`run_batch` per
    RK4 substep count, each row with its own system, law and faults (``model_error``: the
    laws designed on their configs' own physics, the base case's, not the plant's)."""
    n_laws = len(controllers)
    n = len(plants) * n_laws
    laws, refusal = [], []
    cache: dict = {}
    for plant in plants:
        for config in controllers:
            system = config.system if model_error else plant.system
            key = (system, config)
            if key not in cache:
                cache[key] = _law_for(config, system)
            laws.append(cache[key][0])
            refusal.append(cache[key][1])
    res = {name: np.full(n, np.nan) for name in (
        'orbits_to_target', 'initial_amplitude_deg', 'final_amplitude_deg', 'tension_min_N',
        'tension_max_N', 'clamped_fraction', 'theta_max_deg', 'length_max_m')}
    failed_at, failure = np.full(n, -2), np.full(n, -1)
    period_of = np.array([p.system.orbit_period for p in plants for _ in controllers])
    base = plants[0]
    sample_every = max(1, round(base.system.orbit_period / base.control_period
                                / SAMPLES_PER_ORBIT))
    groups: dict[int, list[int]] = {}
    for r, law in enumerate(laws):
        if law is not None:
            groups.setdefault(substeps_for(plants[r // n_laws].system, base.control_period),
                              []).append(r)
    for rows in groups.values():
        rows = np.array(rows)
        row_plants = [plants[r // n_laws] for r in rows]
        batch = run_batch(base, LawBank([laws[r] for r in rows], np.arange(rows.size)),
                          np.array([p.initial_offset for p in row_plants]), steps,
                          sample_every=sample_every, tail_steps=steps,
                          systems=[p.system for p in row_plants],
                          faults=[p.faults for p in row_plants])
        failed_at[rows], failure[rows] = batch.failed_at, batch.failure
        # the samples and the final state (the last sample may come a few steps earlier)
        a1 = np.array([measured_system(plants[r // n_laws].system, laws[r])[1]
                       for r in rows])
        last = np.where(batch.completed, np.hypot(batch.final[:, PHI],
                                                  batch.final[:, OMEGA_PHI] / a1), np.nan)
        amp = np.column_stack([batch.amplitude, last])
        orbits = np.column_stack([np.broadcast_to(batch.sample_orbits, batch.amplitude.shape),
                                  steps * base.control_period / period_of[rows]])
        res['orbits_to_target'][rows] = [
            np.nan if not done else (lambda t: np.nan if t is None else t)(
                orbits_to(a, o, math.radians(target_deg)))
            for a, o, done in zip(amp, orbits, batch.completed)]
        res['initial_amplitude_deg'][rows] = np.degrees(batch.amplitude[:, 0])
        res['final_amplitude_deg'][rows] = np.degrees(last)
        res['tension_min_N'][rows], res['tension_max_N'][rows] = (batch.tension_min,
                                                                  batch.tension_max)
        res['clamped_fraction'][rows] = batch.clamped_steps / steps
        res['theta_max_deg'][rows] = np.degrees(batch.tail_theta_max)
        res['length_max_m'][rows] = batch.tail_length_max
    return ChunkResult(failed_at=failed_at, failure=failure, refusal=tuple(refusal),
                       orbit_period_s=period_of, **res)


def judge(failed_at: np.ndarray, failure: np.ndarray, refusal: Sequence[str],
          orbits_to_target: np.ndarray, theta_max_deg: np.ndarray, length_max: np.ndarray,
          orbits_per_step: np.ndarray, target: Target) -> tuple[list[str], list[str]]:
    """(outcome, reason) per row; ``length_max`` as a fraction of l*."""
    outcomes, reasons = [], []
    for i in range(len(failed_at)):
        if failed_at[i] == -2:
            outcome, reason = 'failed', f'{LAW_REFUSED}: {refusal[i]}'
        elif failed_at[i] >= 0:
            outcome = 'failed'
            reason = (f'{FAILURES[failure[i]]} at orbit '
                      f'{(failed_at[i] + 1) * orbits_per_step[i]:.3f}')
        else:
            why = []
            if math.isnan(orbits_to_target[i]):
                why.append(f'amplitude above {target.amplitude_deg:g} deg at the end')
            if target.theta_max_deg is not None and theta_max_deg[i] > target.theta_max_deg:
                why.append(f'|theta~| reached {theta_max_deg[i]:.3g} deg > '
                           f'{target.theta_max_deg:g}')
            if target.length_max is not None and length_max[i] > target.length_max:
                why.append(f'|l~| reached {100 * length_max[i]:.3g} % of l* > '
                           f'{100 * target.length_max:g}')
            outcome, reason = ('not converged', '; '.join(why)) if why else ('converged', '')
        outcomes.append(outcome)
        reasons.append(reason)
    return outcomes, reasons


@dataclass(frozen=True)
class CampaignResult:
    campaign: Campaign
    table: dict[str, np.ndarray | list]  # column: values, one per row
    steps: int
    tasks: int


def run_campaign(campaign: Campaign, settings: EngineSettings,
                 report: Optional[Report] = None, chunk_samples: Optional[int] = None,
                 say: Callable[[str], None] = lambda line: None) -> CampaignResult:
    """Sample, run every sample under every law where ``settings`` says, judge the rows.

    ``chunk_samples``: samples per task (default: up to CHUNK_SAMPLES, at least as many
    tasks as local workers); the results do not depend on it."""
    from tether_controller.params import load_controller_config
    from tether_hil.offline.loop import steps_for_orbits
    from tether_sim.params import load_plant_config

    plant = load_plant_config(campaign.params_file)
    base = load_controller_config(campaign.params_file)
    steps = steps_for_orbits(plant, campaign.horizon_orbits)
    laws = campaign.laws or (base.law,)
    controllers = tuple(base if base.law == law else base.with_law(law) for law in laws)
    values = sample(campaign, plant)
    plants = sample_plants(campaign, plant, values)
    if chunk_samples is None:
        chunk_samples = min(CHUNK_SAMPLES, math.ceil(campaign.samples / max(2, settings.jobs)))
    chunks = [plants[i:i + chunk_samples] for i in range(0, len(plants), chunk_samples)]
    say(f'{campaign.samples} samples x {len(laws)} law(s) = {campaign.samples * len(laws)} '
        f'runs of {steps} steps in {len(chunks)} task(s)')
    parts = run_tasks(run_chunk, [(c, controllers, steps, campaign.target.amplitude_deg,
                                   campaign.model_error) for c in chunks],
                      settings, report, say=say)
    merged = {f.name: (sum((list(getattr(p, f.name)) for p in parts), [])
                       if f.name == 'refusal' else
                       np.concatenate([getattr(p, f.name) for p in parts]))
              for f in dataclasses.fields(ChunkResult)}
    n_laws = len(laws)
    sample_index = np.repeat(np.arange(campaign.samples), n_laws)
    ls = np.array([base.system.nominal_length if campaign.model_error  # the law's station
                   else p.system.nominal_length for p in plants])[sample_index]
    orbits_per_step = plant.control_period / merged['orbit_period_s']
    outcome, reason = judge(merged['failed_at'], merged['failure'], merged['refusal'],
                            merged['orbits_to_target'], merged['theta_max_deg'],
                            merged['length_max_m'] / ls, orbits_per_step, campaign.target)
    table: dict[str, Any] = {'row': np.arange(sample_index.size), 'sample': sample_index,
                             'law': [laws[i % n_laws] for i in range(sample_index.size)]}
    table |= {name: v[sample_index] for name, v in values.items()}
    table |= {'outcome': outcome, 'reason': reason}
    table |= {name: merged[name] for name in (
        'orbits_to_target', 'initial_amplitude_deg', 'final_amplitude_deg', 'tension_min_N',
        'tension_max_N', 'clamped_fraction', 'theta_max_deg', 'length_max_m')}
    table['length_max_fraction'] = merged['length_max_m'] / ls
    table['failed_at_orbit'] = np.where(merged['failed_at'] >= 0,
                                        (merged['failed_at'] + 1) * orbits_per_step, np.nan)
    return CampaignResult(campaign, table, steps, len(chunks))
