"""``tether-hil campaign``: Monte Carlo dispersion analysis of the closed loop.

A campaign file (YAML, :func:`load_campaign`) names a base case (a params file), the laws,
a seed, a sample count, a horizon [orbits], a target and the dispersions::

    params_file: ../default.yaml        # relative to the campaign file
    laws: [centre_manifold, scheduled]  # or law: NAME; default: the params file's law
    seed: 1
    samples: 200
    horizon_orbits: 20
    target: {amplitude_deg: 2.0, theta_max_deg: 30.0, length_max: 0.2}
    dispersions:
      subsatellite_mass: {distribution: normal, relative: 0.05}
      initial_offset.phi: {distribution: uniform, low: 0.10, high: 0.26}
      sensor_noise_std.phi: {distribution: truncated_normal, mean: 0.0, std: 0.002,
                             low: 0.0, high: 0.01}

Distributions, in the parameter's SI unit (as in the params file): ``normal`` (``mean``,
default the base value; ``std``, or ``relative``: std = relative x |base|), ``uniform``
(``low``, ``high``), ``truncated_normal`` (normal's keys and ``low``, ``high``). Parameters:
:data:`PARAMETERS`, the physics (``orbit_radius``, ...), each component of the initial
offset and of the sensor bias, noise and quantum (``sensor_bias.length``), and the command
faults of :mod:`tether_sim.faults` (``command_delay_periods`` is rounded to an integer).

Sampling (:func:`sample`): every parameter from its own generator seeded with (seed, its
name), all samples up front, so the values do not depend on the chunking, on the workers
or on the other dispersions; each sample's ``fault_seed`` likewise. Every sample runs under
every law (common random numbers); a table row is one (sample, law).

Running: tasks of :data:`CHUNK_SAMPLES` samples through :func:`tether_hil.engine.run_tasks`
(:func:`run_chunk`, on :func:`tether_hil.batch.run_batch`: each row's own system and law,
derived for it as the rig's one params file configures both nodes, and its faults through
the plant's own :class:`tether_sim.faults.FaultBank`).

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
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np
import yaml

from tether_rig.checks import require_number
from tether_rig.errors import ConfigError, quote
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, ROS_PARAMETERS, SHARED_SECTION
from tether_rig.names import STATE_NAMES
from tether_rig.params import SHARED_PARAMS
from tether_controller.law import LawBank, derive
from tether_controller.params import LAWS, USED_BY, ControllerConfig
from tether_hil.batch import FAILURES, run_batch
from tether_hil.compare import orbits_to
from tether_hil.engine import EngineSettings, Report, run_tasks
from tether_sim.integrator import substeps_for
from tether_sim.model import OMEGA_PHI, PHI
from tether_sim.params import PlantConfig

PHYSICS = ('orbit_radius', 'gravitational_parameter', 'subsatellite_mass', 'nominal_length')
SENSOR_FIELDS = {'sensor_bias': 'sensor_bias', 'sensor_noise_std': 'sensor_noise_std',
                 'sensor_quantum': 'sensor_quantum'}
COMMAND_FAULTS = {  # params-file name: FaultConfig field
    'command_delay_periods': 'delay_periods', 'command_drop_probability': 'drop_probability',
    'actuator_time_constant': 'actuator_time_constant',
    'actuator_rate_limit': 'actuator_rate_limit'}
PARAMETERS = (PHYSICS + tuple(f'initial_offset.{c}' for c in STATE_NAMES)
              + tuple(f'{p}.{c}' for p in SENSOR_FIELDS for c in STATE_NAMES)
              + tuple(COMMAND_FAULTS))
INTEGERS = ('command_delay_periods',)
DISTRIBUTIONS = {  # name: (required keys, optional keys); one of std / relative for normals
    'normal': ((), ('mean', 'std', 'relative')),
    'uniform': (('low', 'high'), ()),
    'truncated_normal': (('low', 'high'), ('mean', 'std', 'relative')),
}
TOP_KEYS = ('params_file', 'law', 'laws', 'seed', 'samples', 'horizon_orbits', 'target',
            'dispersions')
TARGET_KEYS = ('amplitude_deg', 'theta_max_deg', 'length_max')
OUTCOMES = ('converged', 'not converged', 'failed')
MAX_SAMPLES = 10_000_000
CHUNK_SAMPLES = 512  # most samples per task (each runs under every law): numpy's cost per
# step and call is paid per task, so tasks are large, and at least two when there is work
SAMPLES_PER_ORBIT = 100  # amplitude samples an orbit: the resolution of orbits to target
MIN_TRUNCATED_MASS = 1e-9  # of the normal inside [low, high]
LAW_REFUSED = 'law refused'


@dataclass(frozen=True)
class Dispersion:
    """How one parameter is sampled (see the module docstring), validated."""

    parameter: str
    distribution: str
    mean: Optional[float] = None  # default: the base value
    std: Optional[float] = None
    relative: Optional[float] = None  # std = relative x |base|
    low: Optional[float] = None
    high: Optional[float] = None

    def __post_init__(self) -> None:
        where = f'dispersions.{self.parameter}'
        if self.parameter not in PARAMETERS:
            raise ConfigError(f'{where}: unknown parameter; dispersible: '
                              f'{", ".join(PARAMETERS)}')
        if self.distribution not in DISTRIBUTIONS:
            raise ConfigError(f'{where}.distribution = {quote(self.distribution)}: must be one '
                              f'of {", ".join(DISTRIBUTIONS)}')
        for name in ('mean', 'std', 'relative', 'low', 'high'):
            if getattr(self, name) is not None:
                require_number(f'{where}.{name}', getattr(self, name))
        if self.distribution != 'uniform':
            if (self.std is None) == (self.relative is None):
                raise ConfigError(f'{where}: a {self.distribution} needs one of std or relative')
            spread = self.std if self.std is not None else self.relative
            if spread <= 0.0:
                raise ConfigError(f'{where}.{"std" if self.std is not None else "relative"} = '
                                  f'{spread!r}: must be > 0')
        if self.low is not None and not self.low < self.high:
            raise ConfigError(f'{where}: low = {self.low!r} must be < high = {self.high!r}')

    def draw(self, base: float, u: np.ndarray) -> np.ndarray:
        """The samples for the uniform numbers ``u`` in [0, 1) (inverse CDF), around the
        parameter's base value ``base``."""
        from scipy.special import ndtr, ndtri

        if self.distribution == 'uniform':
            return self.low + (self.high - self.low) * u
        mean = base if self.mean is None else self.mean
        std = self.std if self.std is not None else self.relative * abs(base)
        where = f'dispersions.{self.parameter}'
        if std <= 0.0:
            raise ConfigError(f'{where}.relative: the base value is 0, so relative gives no '
                              'spread: give std')
        if self.distribution == 'normal':
            return mean + std * ndtri(np.clip(u, 1e-300, None))
        lo, hi = ndtr((self.low - mean) / std), ndtr((self.high - mean) / std)
        if not hi - lo >= MIN_TRUNCATED_MASS:
            raise ConfigError(f'{where}: [{self.low!r}, {self.high!r}] holds almost none of '
                              f'the normal ({mean!r}, {std!r}) (mass {hi - lo:.3g})')
        return np.clip(mean + std * ndtri(lo + (hi - lo) * u), self.low, self.high)


@dataclass(frozen=True)
class Target:
    """Success: A down to ``amplitude_deg`` for good, in-plane maxima within the bounds."""

    amplitude_deg: float = 2.0
    theta_max_deg: Optional[float] = None  # bound on max |theta~| over the run
    length_max: Optional[float] = None  # bound on max |l - l*| / l* over the run

    def __post_init__(self) -> None:
        for name in TARGET_KEYS:
            value = getattr(self, name)
            if value is not None and not require_number(f'target.{name}', value) > 0.0:
                raise ConfigError(f'target.{name} = {value!r}: must be > 0')


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file (see the module docstring)."""

    source: Path  # the campaign file
    params_file: Path
    laws: tuple[str, ...]
    seed: int
    samples: int
    horizon_orbits: float
    target: Target
    dispersions: tuple[Dispersion, ...]


def load_campaign(path: Path) -> Campaign:
    """Read and validate a campaign file; ConfigError naming the file, the key and the
    rule."""
    try:
        return _campaign(path)
    except ConfigError as err:
        raise ConfigError(f'{path}: {err}') from None


def _campaign(path: Path) -> Campaign:
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f'cannot read it ({err.strerror})') from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f'not YAML ({" ".join(str(err).split())[:200]})') from None
    if not isinstance(doc, dict):
        raise ConfigError('must be a mapping of ' + ', '.join(TOP_KEYS))
    unknown = [k for k in doc if k not in TOP_KEYS]
    if unknown:
        raise ConfigError(f'{quote(unknown[0])}: unknown key; expected {", ".join(TOP_KEYS)}')
    for key in ('params_file', 'samples', 'horizon_orbits', 'dispersions'):
        if key not in doc:
            raise ConfigError(f'{key}: missing')
    if not isinstance(doc['params_file'], str) or not doc['params_file']:
        raise ConfigError(f'params_file = {quote(doc["params_file"])}: must be a path')
    params_file = (path.parent / doc['params_file']).resolve()
    if not params_file.is_file():
        raise ConfigError(f'params_file = {doc["params_file"]}: {params_file} is not a file')
    if 'law' in doc and 'laws' in doc:
        raise ConfigError('law and laws: give one of them')
    laws = doc.get('laws', [doc['law']] if 'law' in doc else [])
    key = 'laws' if 'laws' in doc else 'law'
    if not isinstance(laws, list) or any(law not in LAWS for law in laws) \
            or len(set(laws)) != len(laws) or ('laws' in doc and not laws):
        raise ConfigError(f'{key} = {quote(laws)}: must be distinct names among '
                          f'{", ".join(LAWS)}')
    seed = require_number('seed', doc.get('seed', 1), integer=True)
    if not 0 <= seed < 2 ** 63:
        raise ConfigError(f'seed = {seed!r}: must be in [0, 2^63)')
    samples = require_number('samples', doc['samples'], integer=True)
    if not 1 <= samples <= MAX_SAMPLES:
        raise ConfigError(f'samples = {samples!r}: must be in 1..{MAX_SAMPLES:,}')
    horizon = require_number('horizon_orbits', doc['horizon_orbits'])
    if not horizon > 0.0:
        raise ConfigError(f'horizon_orbits = {horizon!r}: must be > 0')
    target = doc.get('target', {})
    if not isinstance(target, dict) or any(k not in TARGET_KEYS for k in target):
        raise ConfigError(f'target = {quote(target)}: must be a mapping of '
                          f'{", ".join(TARGET_KEYS)}')
    dispersions = doc['dispersions'] or {}
    if not isinstance(dispersions, dict):
        raise ConfigError('dispersions: must be a mapping of parameter: {distribution: ...}')
    out = []
    for name, spec in dispersions.items():
        if not isinstance(spec, dict) or 'distribution' not in spec:
            raise ConfigError(f'dispersions.{name} = {quote(spec)}: must be a mapping with '
                              'distribution: ' + ' | '.join(DISTRIBUTIONS))
        kind = spec['distribution']
        required, optional = DISTRIBUTIONS.get(kind, ((), ()))
        keys = [k for k in spec if k != 'distribution']
        extra = [k for k in keys if k not in required + optional]
        missing = [k for k in required if k not in spec]
        if kind in DISTRIBUTIONS and (extra or missing):
            raise ConfigError(f'dispersions.{name}: a {kind} takes '
                              f'{", ".join(required + optional)}'
                              + (f'; {", ".join(missing)} missing' if missing else
                                 f'; not {", ".join(extra)}'))
        out.append(Dispersion(str(name), kind, **{k: spec[k] for k in keys}))
    return Campaign(source=path, params_file=params_file, laws=tuple(laws), seed=seed,
                    samples=samples, horizon_orbits=float(horizon), target=Target(**target),
                    dispersions=tuple(out))


def base_value(plant: PlantConfig, parameter: str) -> float:
    """The base case's value of a dispersible parameter."""
    name, _, channel = parameter.partition('.')
    if name in PHYSICS:
        return float(getattr(plant.system, name))
    if name == 'initial_offset':
        return float(plant.initial_offset[STATE_NAMES.index(channel)])
    if name in SENSOR_FIELDS:
        return float(getattr(plant.faults, SENSOR_FIELDS[name])[STATE_NAMES.index(channel)])
    return float(getattr(plant.faults, COMMAND_FAULTS[name]))


def _stream(seed: int, name: str) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        [seed, *name.encode()])))


def sample(campaign: Campaign, plant: PlantConfig) -> dict[str, np.ndarray]:
    """Every dispersed parameter's samples, and ``fault_seed``: (samples,) each."""
    out = {}
    for d in campaign.dispersions:
        try:
            values = d.draw(base_value(plant, d.parameter),
                            _stream(campaign.seed, d.parameter).random(campaign.samples))
        except ConfigError as err:
            raise ConfigError(f'{campaign.source}: {err}') from None
        out[d.parameter] = np.rint(values).astype(np.int64) if d.parameter in INTEGERS \
            else values
    out['fault_seed'] = _stream(campaign.seed, 'fault_seed').integers(
        0, 2 ** 63, campaign.samples, dtype=np.int64)
    return out


def sample_plant(plant: PlantConfig, values: Mapping[str, Any]) -> PlantConfig:
    """The base plant with one sample's ``values`` (parameter: value); ConfigError when
    the sample is not a valid plant."""
    system = dataclasses.replace(plant.system, **{k: float(values[k]) for k in PHYSICS
                                                  if k in values})
    offset = list(plant.initial_offset)
    sensor = {name: list(getattr(plant.faults, name)) for name in SENSOR_FIELDS.values()}
    command = {}
    for parameter, value in values.items():
        name, _, channel = parameter.partition('.')
        if name == 'initial_offset':
            offset[STATE_NAMES.index(channel)] = float(value)
        elif name in SENSOR_FIELDS:
            sensor[SENSOR_FIELDS[name]][STATE_NAMES.index(channel)] = float(value)
        elif name in COMMAND_FAULTS:
            command[COMMAND_FAULTS[name]] = int(value) if name in INTEGERS else float(value)
    faults = dataclasses.replace(plant.faults, seed=int(values['fault_seed']), **command,
                                 **{k: tuple(v) for k, v in sensor.items()})
    return dataclasses.replace(plant, system=system, initial_offset=tuple(offset),
                               faults=faults)


def sample_plants(campaign: Campaign, plant: PlantConfig,
                  values: Mapping[str, np.ndarray]) -> list[PlantConfig]:
    """Every sample's plant, checked before any work: ConfigError naming the sample."""
    out = []
    for i in range(campaign.samples):
        row = {k: v[i] for k, v in values.items()}
        try:
            out.append(sample_plant(plant, row))
        except ConfigError as err:
            shown = ', '.join(f'{k} = {v:.6g}' for k, v in row.items() if k != 'fault_seed')
            raise ConfigError(f'{campaign.source}: sample {i} ({shown}) is not a valid plant: '
                              f'{err} (bound the dispersion, e.g. a truncated_normal)') from None
    return out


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
    except (ConfigError, RuntimeError) as err:
        return None, str(err)


def run_chunk(plants: Sequence[PlantConfig], controllers: Sequence[ControllerConfig],
              steps: int, target_deg: float) -> ChunkResult:
    """Every plant under every law (a task of the campaign): one :func:`run_batch` per
    RK4 substep count, each row with its own system, law and faults."""
    n_laws = len(controllers)
    n = len(plants) * n_laws
    laws, refusal = [], []
    cache: dict = {}
    for plant in plants:
        for config in controllers:
            key = (plant.system, config)
            if key not in cache:
                cache[key] = _law_for(config, plant.system)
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
            groups.setdefault(substeps_for(law.system, base.control_period), []).append(r)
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
        a1 = np.array([laws[r].a1 for r in rows])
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


def wilson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate (``trials`` >= 1)."""
    from scipy.special import ndtri

    z = float(ndtri(0.5 + 0.5 * confidence))
    p = successes / trials
    z2n = z * z / trials
    centre = (p + 0.5 * z2n) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / trials + z2n / (4.0 * trials))
    return max(0.0, centre - half), min(1.0, centre + half)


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
    from tether_hil.simulate import steps_for_orbits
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
    parts = run_tasks(run_chunk, [(c, controllers, steps, campaign.target.amplitude_deg)
                                  for c in chunks], settings, report, say=say)
    merged = {f.name: (sum((list(getattr(p, f.name)) for p in parts), [])
                       if f.name == 'refusal' else
                       np.concatenate([getattr(p, f.name) for p in parts]))
              for f in dataclasses.fields(ChunkResult)}
    n_laws = len(laws)
    sample_index = np.repeat(np.arange(campaign.samples), n_laws)
    ls = np.array([p.system.nominal_length for p in plants])[sample_index]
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


PERCENTILES = (5, 50, 95, 99)
WORST = 5  # worst cases per law in the summary


def badness(table: Mapping[str, Any], i: int, target: Target) -> tuple:
    """Sort key, worst first: failed (earliest), not converged (farthest past the target:
    the largest of final A / target and each in-plane maximum / its bound), then converged
    (slowest)."""
    outcome = OUTCOMES.index(table['outcome'][i])
    if outcome == 2:
        return (-2, np.nan_to_num(table['failed_at_orbit'][i], nan=-1.0))
    if outcome == 1:
        ratios = [table['final_amplitude_deg'][i] / target.amplitude_deg]
        if target.theta_max_deg is not None:
            ratios.append(table['theta_max_deg'][i] / target.theta_max_deg)
        if target.length_max is not None:
            ratios.append(table['length_max_fraction'][i] / target.length_max)
        return (-1, -max(ratios))
    return (0, -table['orbits_to_target'][i])


def reason_kinds(outcome: str, reason: str) -> list[str]:
    """The kinds of a row's reason, without its numbers (what the summary counts)."""
    if outcome == 'failed':
        return [reason.split(' at orbit')[0].split(':')[0]]
    if outcome == 'not converged':
        return [part.split(' reached')[0].split(' above')[0] + ' beyond the target'
                for part in reason.split('; ')]
    return []


def summarize(result: CampaignResult, confidence: float = 0.95) -> dict:
    """Per law: success rate and its Wilson interval, outcome and reason counts,
    percentiles, tension range, the worst rows."""
    t = result.table
    c = result.campaign
    laws = {}
    for law in dict.fromkeys(t['law']):
        rows = [i for i, name in enumerate(t['law']) if name == law]
        outcome = [t['outcome'][i] for i in rows]
        k = outcome.count('converged')
        reached = np.array([t['orbits_to_target'][i] for i in rows
                            if t['outcome'][i] == 'converged'])
        reasons: dict[str, int] = {}
        for i in rows:
            for kind in reason_kinds(t['outcome'][i], t['reason'][i]):
                reasons[kind] = reasons.get(kind, 0) + 1
        worst = sorted(rows, key=lambda i: badness(t, i, c.target))[:WORST]
        lo, hi = wilson(k, len(rows), confidence)
        laws[law] = {
            'runs': len(rows), 'converged': k,
            'not_converged': outcome.count('not converged'), 'failed': outcome.count('failed'),
            'success_rate': k / len(rows), 'success_interval': [lo, hi],
            'reasons': reasons,
            'orbits_to_target_percentiles': {
                f'p{q}': float(np.percentile(reached, q)) if reached.size else None
                for q in PERCENTILES},
            'tension_min_N': float(np.nanmin(np.asarray(t['tension_min_N'])[rows]))
            if np.isfinite(np.asarray(t['tension_min_N'])[rows]).any() else None,
            'tension_max_N': float(np.nanmax(np.asarray(t['tension_max_N'])[rows]))
            if np.isfinite(np.asarray(t['tension_max_N'])[rows]).any() else None,
            'theta_max_deg_p95': float(np.nanpercentile(np.asarray(t['theta_max_deg'])[rows],
                                                        95))
            if np.isfinite(np.asarray(t['theta_max_deg'])[rows]).any() else None,
            'worst': [{'row': int(i), 'sample': int(t['sample'][i]),
                       'outcome': t['outcome'][i], 'reason': t['reason'][i],
                       'orbits_to_target': t['orbits_to_target'][i],
                       'final_amplitude_deg': t['final_amplitude_deg'][i],
                       'values': {d.parameter: t[d.parameter][i] for d in c.dispersions}}
                      for i in worst],
        }
    return {'campaign': str(c.source), 'params_file': str(c.params_file), 'seed': c.seed,
            'samples': c.samples, 'horizon_orbits': c.horizon_orbits, 'steps': result.steps,
            'target': dataclasses.asdict(c.target), 'confidence': confidence,
            'dispersed': [d.parameter for d in c.dispersions], 'tasks': result.tasks,
            'laws': laws}


def row_params(result: CampaignResult, row: int) -> dict[str, dict[str, Any]]:
    """The params file (sections) that runs ``row`` alone: the base case with the row's
    sampled values, its fault seed and its law, every value written out."""
    from tether_controller.params import controller_values
    from tether_sim.params import plant_values

    t = result.table
    c = result.campaign
    values = {d.parameter: t[d.parameter][row] for d in c.dispersions}
    values['fault_seed'] = t['fault_seed'][row]
    plant = sample_plant(_base_plant(c), values)
    shared_names = [p.name for p in SHARED_PARAMS]
    plant_all = plant_values(c.params_file)
    controller_all = controller_values(c.params_file)
    shared = {k: plant_all[k] for k in shared_names if plant_all[k] is not None}
    shared |= {k: float(getattr(plant.system, k)) for k in PHYSICS}
    node = {k: v for k, v in plant_all.items() if k not in shared_names and v is not None}
    node['initial_offset'] = [float(v) for v in plant.initial_offset]
    for name, field in SENSOR_FIELDS.items():
        node[name] = [float(v) for v in getattr(plant.faults, field)]
    for name, field in COMMAND_FAULTS.items():
        node[name] = getattr(plant.faults, field)
    node['fault_seed'] = int(plant.faults.seed)
    law = t['law'][row]
    unused = {name for name, laws in USED_BY.items() if law not in laws}
    unused |= {f'k{i}' for i in range(1, 5)} if 'gains' in unused else set()
    controller = {k: v for k, v in controller_all.items()
                  if k not in shared_names and v is not None and k not in unused}
    controller['law'] = law
    return {SHARED_SECTION: shared, PLANT_NODE: node, CONTROLLER_NODE: controller}


def _base_plant(campaign: Campaign) -> PlantConfig:
    from tether_sim.params import load_plant_config

    return load_plant_config(campaign.params_file)


def write_row_params(result: CampaignResult, row: int, path: Path) -> Path:
    """The row's params file (:func:`row_params`), its outcome and replay in a header."""
    from tether_hil.tune import ParamsDumper

    sections = row_params(result, row)
    t = result.table
    header = (f'# tether-hil campaign {result.campaign.source}, row {row} (sample '
              f'{t["sample"][row]}, law {t["law"][row]}): {t["outcome"][row]}'
              + (f' ({t["reason"][row]})' if t['reason'][row] else '') + '\n'
              f'# replay: tether-hil simulate --params-file {path} --orbits '
              f'{result.campaign.horizon_orbits:g} --bag BAG\n')
    body = yaml.dump({name: {ROS_PARAMETERS: v} for name, v in sections.items()},
                     Dumper=ParamsDumper, sort_keys=False, width=99)
    path.write_text(header + body)
    return path


def replay_outcome(params_file: Path, horizon_orbits: float, target: Target
                   ) -> tuple[str, str, Optional[float]]:
    """(outcome, reason, orbits to target) of one row replayed by the scalar simulator,
    as ``tether-hil simulate --params-file ROW.yaml`` runs it, judged as the campaign
    judges its rows (the amplitude at every step)."""
    from tether_controller.params import load_controller_config
    from tether_hil.compare import theta_offset_deg
    from tether_hil.simulate import amplitude, simulate, steps_for_orbits
    from tether_sim.model import LENGTH
    from tether_sim.params import load_plant_config

    plant = load_plant_config(params_file)
    law = derive(load_controller_config(params_file))
    steps = steps_for_orbits(plant, horizon_orbits)
    traj = simulate(plant, law, steps)
    orbits = np.arange(steps + 1) * plant.control_period / plant.system.orbit_period
    reached = orbits_to(amplitude(traj.states, law.a1), orbits,
                        math.radians(target.amplitude_deg))
    ls = plant.system.nominal_length
    outcome, reason = judge(
        np.array([-1]), np.array([-1]), [''],
        np.array([math.nan if reached is None else reached]),
        np.array([np.max(np.abs(theta_offset_deg(traj.states[1:], plant)))]),
        np.array([np.max(np.abs(traj.states[1:, LENGTH] - ls)) / ls]),
        np.array([plant.control_period / plant.system.orbit_period]), target)
    return outcome[0], reason[0], reached


TABLE_FORMATS = ('parquet', 'csv')


def have_pyarrow() -> bool:
    try:
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_table(result: CampaignResult, path: Path, fmt: str) -> Path:
    """One row per run: Parquet (pyarrow) or CSV, the columns of ``result.table``."""
    columns = {name: list(v) if isinstance(v, list) else np.asarray(v)
               for name, v in result.table.items()}
    if fmt == 'parquet':
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table(columns), path)
        return path
    import csv

    with path.open('w', newline='') as out:
        writer = csv.writer(out)
        writer.writerow(columns)
        for row in zip(*columns.values()):
            writer.writerow(['' if isinstance(v, float) and math.isnan(v)
                             else repr(float(v)) if isinstance(v, (float, np.floating))
                             else str(v) for v in row])
    return path


def read_table(path: Path) -> dict[str, list]:
    """The table written by :func:`write_table` (either format), as lists."""
    if path.suffix == '.parquet':
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pydict()
    import csv

    with path.open(newline='') as f:
        rows = list(csv.reader(f))
    return {name: [r[j] for r in rows[1:]] for j, name in enumerate(rows[0])}


def summary_text(summary: Mapping[str, Any], paths: Mapping[str, Any]) -> str:
    """The summary for people: a table per law, the worst cases and their replay."""
    lines = [f'campaign {summary["campaign"]}: {summary["samples"]} samples, seed '
             f'{summary["seed"]}, {summary["horizon_orbits"]:g} orbits ({summary["steps"]} '
             f'steps), target A <= {summary["target"]["amplitude_deg"]:g} deg',
             f'dispersed: {", ".join(summary["dispersed"]) or "nothing"}', '']
    conf = f'{100 * summary["confidence"]:g} %'
    lines.append(f'{"law":<16} {"converged":>10} {conf + " interval":>20} {"failed":>7} '
                 f'{"orbits to target p5/p50/p95":>28} {"-T range [N]":>16}')
    for law, row in summary['laws'].items():
        lo, hi = row['success_interval']
        pct = row['orbits_to_target_percentiles']
        orbits = '/'.join('-' if pct[f'p{q}'] is None else f'{pct[f"p{q}"]:.2f}'
                          for q in (5, 50, 95))
        band = '-' if row['tension_min_N'] is None \
            else f'{row["tension_min_N"]:.1f}..{row["tension_max_N"]:.1f}'
        lines.append(f'{law:<16} {100 * row["success_rate"]:>9.1f}% '
                     f'{f"{100 * lo:.1f}..{100 * hi:.1f} %":>20} {row["failed"]:>7} '
                     f'{orbits:>28} {band:>16}')
    for law, row in summary['laws'].items():
        if row['reasons']:
            lines.append(f'{law}: ' + ', '.join(f'{n} {k}' for k, n in row['reasons'].items()))
    lines.append('')
    lines.append('worst cases (replay: tether-hil simulate --params-file FILE --orbits '
                 f'{summary["horizon_orbits"]:g} --bag BAG):')
    for law, row in summary['laws'].items():
        for w in row['worst']:
            what = w['outcome'] + (f' ({w["reason"]})' if w['reason'] else
                                   f' after {w["orbits_to_target"]:.2f} orbits')
            replayed = f' [replayed: {w["replayed_outcome"]}]' if 'replayed_outcome' in w else ''
            lines.append(f'  row {w["row"]:>6} {law:<16} {what}{replayed}: '
                         f'{w.get("params_file", "")}')
    lines.append('')
    lines += [f'{name}: {value}' for name, value in paths.items()]
    return '\n'.join(lines) + '\n'


OUTCOME_COLOURS = {'converged': 'tab:green', 'not converged': 'tab:orange',
                   'failed': 'tab:red'}
LAW_MARKERS = 'o^sDv'


def plot_histograms(result: CampaignResult, path: Path) -> Path:
    """Histograms per law: orbits to target, the applied tension range, max |theta~|."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = result.table
    laws = list(dict.fromkeys(t['law']))
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.0), constrained_layout=True)
    law_of = np.array(t['law'])

    def finite(name: str) -> np.ndarray:
        v = np.asarray(t[name], dtype=float)
        return v[np.isfinite(v)]

    def bins(*names: str):  # shared by the laws, so their histograms compare
        v = np.concatenate([finite(name) for name in names])
        return np.histogram_bin_edges(v, 40) if v.size else 10
    edges = (bins('orbits_to_target'), bins('tension_min_N', 'tension_max_N'),
             bins('theta_max_deg'))
    for law in laws:
        rows = law_of == law
        reached = np.asarray(t['orbits_to_target'])[rows]
        reached = reached[np.isfinite(reached)]
        axes[0].hist(reached, bins=edges[0], alpha=0.6, label=f'{law} ({reached.size} reached)')
        for name, style in (('tension_min_N', 'min'), ('tension_max_N', 'max')):
            v = np.asarray(t[name])[rows]
            axes[1].hist(v[np.isfinite(v)], bins=edges[1], alpha=0.5, label=f'{law} {style}')
        v = np.asarray(t['theta_max_deg'])[rows]
        axes[2].hist(v[np.isfinite(v)], bins=edges[2], alpha=0.6, label=law)
    axes[2].set_yscale('log')
    axes[0].set_xlabel(f'orbits to A <= {result.campaign.target.amplitude_deg:g} deg')
    axes[1].set_xlabel('applied -T over the run: smallest and largest [N]')
    axes[2].set_xlabel('max |theta~| over the run [deg]')
    for ax in axes:
        ax.set_ylabel('runs')
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f'{result.campaign.source.name}: {result.campaign.samples} samples, seed '
                 f'{result.campaign.seed}, {result.campaign.horizon_orbits:g} orbits')
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_dispersions(result: CampaignResult, path: Path) -> Path:
    """Final amplitude against each dispersed parameter, coloured by outcome, one marker
    per law."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = result.table
    names = [d.parameter for d in result.campaign.dispersions] or ['sample']
    cols = min(4, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False,
                             constrained_layout=True)
    outcome = np.array(t['outcome'])
    law_of = np.array(t['law'])
    final = np.asarray(t['final_amplitude_deg'], dtype=float)
    final = np.where(np.isfinite(final), final, np.nanmax(final, initial=1.0) * 2.0)
    for k, name in enumerate(names):
        ax = axes[k // cols][k % cols]
        x = np.asarray(t[name], dtype=float)
        for j, law in enumerate(dict.fromkeys(t['law'])):
            for verdict, colour in OUTCOME_COLOURS.items():
                mask = (outcome == verdict) & (law_of == law)
                if mask.any():
                    ax.scatter(x[mask], final[mask], s=9, color=colour,
                               marker=LAW_MARKERS[j % len(LAW_MARKERS)],
                               label=f'{law}: {verdict}' if k == 0 else None)
        ax.axhline(result.campaign.target.amplitude_deg, color='k', lw=0.8, ls='--')
        ax.set_yscale('log')
        ax.set_xlabel(name)
        ax.set_ylabel('final A [deg]')
        ax.grid(True, alpha=0.3)
    for k in range(len(names), rows * cols):
        axes[k // cols][k % cols].remove()
    fig.legend(loc='outside lower center', ncols=3, fontsize=8)
    fig.suptitle(f'outcome against each dispersed parameter (failed: plotted above the '
                 f'top; dashed: the {result.campaign.target.amplitude_deg:g} deg target)')
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
