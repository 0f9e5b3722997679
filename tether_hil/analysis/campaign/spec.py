"""The campaign file: its schema, read and validated into a :class:`Campaign`.

A campaign file (YAML, :func:`load_campaign`) names a base case (a params file), the laws,
a seed, a sample count, a horizon [orbits], a target and the dispersions::

    params_file: ../default.yaml        # relative to the campaign file
    laws: [centre_manifold, scheduled]  # or law: NAME; default: the params file's law
    seed: 1
    samples: 200
    horizon_orbits: 20
    target: {amplitude_deg: 2.0, theta_max_deg: 30.0, length_max: 0.2}
    model_error: false                  # true: laws designed on the base physics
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
Each sample's laws are derived for its own physics (the controller knows the truth), or
with ``model_error: true`` for the base case's: the dispersed physics is then the plant's
alone, a model error (README "Model error"), and each run is measured in its truth about
the station the law holds (:func:`tether_hil.offline.metrics.measured_system`).
The file is bounded as a params file is (:func:`tether_rig.params.bounded_text`: a regular
file, at most ``MAX_FILE_BYTES``, nested at most ``MAX_DEPTH``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import yaml

from tether_controller.params import LAWS
from tether_rig.checks import require_number
from tether_rig.errors import ConfigError, quote
from tether_rig.names import STATE_NAMES
from tether_rig.params import bounded_text, check_depth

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
            'dispersions', 'model_error')
TARGET_KEYS = ('amplitude_deg', 'theta_max_deg', 'length_max')
OUTCOMES = ('converged', 'not converged', 'failed')
WHAT = 'campaign file'  # bounded as a params file (tether_rig.params.bounded_text)
MAX_SAMPLES = 10_000_000


MIN_TRUNCATED_MASS = 1e-9  # of the normal inside [low, high]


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
    model_error: bool = False  # the laws designed on the base case's physics, not the sample's


def load_campaign(path: Path) -> Campaign:
    """Read and validate a campaign file; ConfigError naming the file, the key and the
    rule."""
    text = bounded_text(path, WHAT)
    check_depth(path, text, WHAT)
    try:
        return _campaign(path, text)
    except ConfigError as err:
        raise ConfigError(f'{path}: {err}') from None


def _campaign(path: Path, text: str) -> Campaign:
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
    model_error = doc.get('model_error', False)
    if not isinstance(model_error, bool):
        raise ConfigError(f'model_error = {quote(model_error)}: must be true or false')
    return Campaign(source=path, params_file=params_file, laws=tuple(laws), seed=seed,
                    samples=samples, horizon_orbits=float(horizon), target=Target(**target),
                    dispersions=tuple(out), model_error=model_error)
