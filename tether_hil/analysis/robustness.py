"""``tether-hil robustness``: how the law copes with each injected fault, as a Markdown table.

Each case runs :func:`tether_hil.offline.loop.simulate` (the plant's own fault code, see
:mod:`tether_sim.faults`) from the params file with one fault added on top of the file's own
settings, all with ``fault_seed`` = ``SEED``. Columns, from the true states:

* damps phi: the final amplitude A = sqrt(phi^2 + (omega_phi / a1)^2) is below half the
  initial one while the station is kept: over the last orbit |theta~| <= ``THETA_HELD_DEG``
  and |l - l*| <= ``LENGTH_HELD`` l* (else "no, in-plane lost": phi may shrink while the
  tether winds round or reels out, which is no damping; "no, off station" when theta~ is
  held but l settles outside ``LENGTH_HELD`` l*, as a law without integral action does when
  its model's nominal tension is not the truth's);
* last-orbit max |theta~| [deg] and |l - l*| [m];
* fitted decay: the least-squares slope of 1/A^2 [rad^-2 per orbit] over the run, and the
  nominal case's slope divided by it ("x slower"; below 1: faster);
* orbits to A <= target: the first time the amplitude falls to ``target_deg``;
* where the in-plane loop was lost, neither the decay nor the orbits to target mean
  anything: they are None ("-" in the table);
* the range of the applied tension -T [N] and the share of clamped commands;
* box: the first time [orbits] from which the state stays in the optimum's terminal box to
  the end (``orbits_to_target`` of ``simulate``), and its ratio to the time-optimal bound
  when one is given (the issue's target: within ``RATIO_TARGET`` x, the loop kept).

With ``model_errors`` the table adds a row per constant of ``MODEL_CONSTANTS`` at
-``MODEL_ERROR`` and +``MODEL_ERROR``: the plant integrates the perturbed truth while the law
stays designed on the params file's (nominal) values, as a params file whose plant section
overrides the constant runs (README "Model error"). The figures are the truth's, about the
station the law holds (:func:`tether_hil.offline.metrics.measured_in`: an l* error only
starts the tether that far from the station). A perturbed plant the rig refuses (r0 - 10 %
of a low orbit lies inside the Earth) is a row "not run" naming why.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from tether_controller.law import TensionLaw
from tether_hil.offline.engine import Engine, EngineSettings, Report
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import (amplitude, fitted_decay_per_orbit, measured_in,
                                        orbits_to_terminal, theta_offset_deg)
from tether_hil.offline.trajectory import Trajectory
from tether_rig.errors import ConfigError
from tether_sim.model import LENGTH, PHI_LIMIT
from tether_sim.params import PlantConfig

SEED = 1
THETA_HELD_DEG = 5.0
LENGTH_HELD = 0.05  # of l*
NOISE_LEVELS = (1e-3, 1e-2, 3e-2)  # std as a share of each channel's scale (see noise_std)
DROP_PROBABILITY = 0.1
DELAYS = (1, 2, 3, 4, 5)  # control periods
LAGS_S = (10.0, 30.0, 100.0, 300.0)  # actuator time constants [s]
RATE_LIMITS = (0.1, 0.02)  # [N/s], with the 30 s lag
RATE_LIMITS_ALONE = (2.0, 0.5)  # [N/s], without a lag
MODEL_ERROR = 0.10  # relative error of a constant in the plant's truth
# (TetherSystem field, its symbol, its unit and the unit's size)
MODEL_CONSTANTS = (('subsatellite_mass', 'm', 'kg', 1.0), ('nominal_length', 'l*', 'km', 1e3),
                   ('gravitational_parameter', 'mu', 'km^3/s^2', 1e9),
                   ('orbit_radius', 'r0', 'km', 1e3))
DEFAULT_TARGET_DEG = 2.0  # the amplitude of the orbits-to-target column [deg]
RATIO_TARGET = 1.5  # issue 26: the box within 1.5 x the bound under each fault alone


@dataclass(frozen=True)
class Case:
    name: str
    changes: dict  # FaultConfig fields
    truth: dict = field(default_factory=dict)  # TetherSystem fields of the plant only


@dataclass(frozen=True)
class Row:
    case: str
    damps: bool
    fitted_decay_per_orbit: Optional[float]  # None: in-plane loop lost
    slowdown: Optional[float]  # nominal slope / this slope; None: in-plane loop lost
    station_kept: bool
    theta_last_deg: float  # max |theta~| over the last orbit
    length_last_m: float  # max |l - l*| over the last orbit
    orbits_to_target: Optional[float]
    initial_amplitude_deg: float
    final_amplitude_deg: float
    tension_min_N: float
    tension_max_N: float
    clamped_fraction: float
    orbits_to_box: Optional[float] = None  # None: the run ends outside the terminal box
    refused: str = ''  # why the case was not run ('': it was)


def noise_std(config: PlantConfig, level: float) -> tuple[float, ...]:
    """level x (1 rad, Omega, 1 rad, Omega, l*, l* Omega): phi, omega_phi, ..., v."""
    sys_ = config.system
    omega, ls = sys_.orbit_rate, sys_.nominal_length
    return tuple(level * s for s in (1.0, omega, 1.0, omega, ls, ls * omega))


def model_error_cases(config: PlantConfig) -> list[Case]:
    """Each of ``MODEL_CONSTANTS`` at -/+ ``MODEL_ERROR`` in the plant only."""
    out = []
    for name, symbol, unit, size in MODEL_CONSTANTS:
        for sign in (-1.0, 1.0):
            value = getattr(config.system, name) * (1.0 + sign * MODEL_ERROR)
            out.append(Case(f'model error: {symbol} {sign * MODEL_ERROR:+.0%} in the plant '
                            f'({value / size:.5g} {unit})', {}, {name: value}))
    return out


def cases(config: PlantConfig, model_errors: bool = False) -> list[Case]:
    out = [Case('no fault', {})]
    out += [Case(f'sensor noise {level:g} of scale ({math.degrees(level):.2g} deg on the '
                 'angles)', {'sensor_noise_std': noise_std(config, level)})
            for level in NOISE_LEVELS]
    out.append(Case(f'{DROP_PROBABILITY:.0%} commands dropped',
                    {'drop_probability': DROP_PROBABILITY}))
    out += [Case(f'delay {d} period(s) ({d * config.control_period:g} s)',
                 {'delay_periods': d}) for d in DELAYS]
    out += [Case(f'actuator lag tau = {tau:g} s', {'actuator_time_constant': tau})
            for tau in LAGS_S]
    out += [Case(f'actuator lag tau = {LAGS_S[1]:g} s, rate limit {rate:g} N/s',
                 {'actuator_time_constant': LAGS_S[1], 'actuator_rate_limit': rate})
            for rate in RATE_LIMITS]
    out += [Case(f'rate limit {rate:g} N/s (no lag)', {'actuator_rate_limit': rate})
            for rate in RATE_LIMITS_ALONE]
    return out + (model_error_cases(config) if model_errors else [])


def plant_for(config: PlantConfig, case: Case) -> PlantConfig:
    """The plant of ``case``: its faults on the file's, seeded ``SEED``, and its truth
    (ConfigError if the rig refuses that plant)."""
    return dataclasses.replace(
        config, faults=dataclasses.replace(config.faults, seed=SEED, **case.changes),
        system=dataclasses.replace(config.system, **case.truth))


def refused_row(name: str, reason: str) -> Row:
    nan = math.nan
    return Row(name, False, None, None, False, nan, nan, None, nan, nan, nan, nan, nan,
               refused=reason)


def row(name: str, traj: Trajectory, law: TensionLaw, nominal_slope: Optional[float],
        target_deg: float) -> Row:
    """The row of one run, measured in its plant's truth (:func:`measured_in`)."""
    system, a1 = measured_in(traj, law)
    amp = amplitude(traj.states, a1)
    orbits = traj.stamps_ns / 1e9 / system.orbit_period
    slope = fitted_decay_per_orbit(traj.stamps_ns, traj.states, a1, system.orbit_period)
    below = np.flatnonzero(amp <= math.radians(target_deg))
    last = orbits >= orbits[-1] - 1.0
    theta = float(np.max(np.abs(theta_offset_deg(traj.states[last], system))))
    length = float(np.max(np.abs(traj.states[last, LENGTH] - system.nominal_length)))
    kept = theta <= THETA_HELD_DEG and length <= LENGTH_HELD * system.nominal_length
    slowdown = (nominal_slope if nominal_slope is not None else slope) / slope
    return Row(name, bool(amp[-1] < 0.5 * amp[0]) and kept, slope if kept else None,
               slowdown if kept else None, kept, theta, length,
               float(orbits[below[0]]) if below.size and kept else None,
               math.degrees(amp[0]), math.degrees(amp[-1]),
               float(np.min(-traj.applied)), float(np.max(-traj.applied)),
               float(np.mean(traj.clamped)), orbits_to_terminal(traj, system, a1))


def box_ratio(r: Row, bound: Optional[float]) -> Optional[float]:
    """The row's orbits to the box over the bound (None: no bound, or the box not reached)."""
    return None if bound is None or r.orbits_to_box is None else r.orbits_to_box / bound


def check_target(target_deg: float) -> None:
    """ConfigError unless an amplitude can cross ``target_deg``."""
    if not 0.0 < target_deg < math.degrees(PHI_LIMIT):
        raise ConfigError(f'target_deg = {target_deg!r}: must be in '
                          f'(0, {math.degrees(PHI_LIMIT):g}) deg')


def robustness(config: PlantConfig, law: TensionLaw, orbits: float,
               target_deg: float = DEFAULT_TARGET_DEG,
               engine: Optional[Engine] = None, report: Optional[Report] = None,
               model_errors: bool = False) -> list[Row]:
    """One row per case of :func:`cases`, each case a task (a scalar :func:`simulate`) on
    ``engine`` (default: in this process), ``report(done, total)`` as they complete."""
    steps = steps_for_orbits(config, orbits)
    check_target(target_deg)
    plants: list[PlantConfig | str] = []
    for case in cases(config, model_errors):
        try:
            plants.append(plant_for(config, case))
        except ConfigError as err:
            plants.append(str(err))
    tasks = [(p, law, steps) for p in plants if isinstance(p, PlantConfig)]
    trajectories = iter((engine or Engine(EngineSettings())).run(simulate, tasks, report))
    rows: list[Row] = []
    for case, plant in zip(cases(config, model_errors), plants):
        rows.append(refused_row(case.name, plant) if isinstance(plant, str) else row(
            case.name, next(trajectories), law,
            rows[0].fitted_decay_per_orbit if rows else None, target_deg))
    return rows


def _cell(value: Optional[float], spec: str, kept: bool, absent: str = 'never') -> str:
    """A number of the table; '-' where the in-plane loop was lost."""
    if not kept:
        return '-'
    return absent if value is None else format(value, spec)


def _verdict(r: Row) -> str:
    if r.station_kept:
        return 'yes' if r.damps else 'no'
    if r.theta_last_deg <= THETA_HELD_DEG:
        return f'no, off station (\\|l - l*\\| > {LENGTH_HELD:.0%} l*)'
    return 'no, in-plane lost'


def _box(r: Row, bound: Optional[float]) -> str:
    if r.orbits_to_box is None:
        return 'never'
    ratio = box_ratio(r, bound)
    return f'{r.orbits_to_box:.3f}' + ('' if ratio is None else f' ({ratio:.2f}x)')


def markdown(rows: list[Row], orbits: float, target_deg: float, source: str,
             bound: Optional[float] = None, model_errors: bool = False) -> str:
    flags = ('' if target_deg == DEFAULT_TARGET_DEG else f' --target-deg {target_deg:g}') + (
        ' --model-error' if model_errors else '') + (
        '' if bound is None else f' --optimal {bound:g}')
    box = ('box [orbits]' if bound is None else
           f'box [orbits] (x the bound {bound:g}; target <= {RATIO_TARGET:g}x)')
    head = (f'# Robustness to injected faults\n\nProduced by `tether-hil robustness '
            f'--params-file {source} --orbits {orbits:g}{flags}`: {orbits:g} orbits from '
            f'A0 = {rows[0].initial_amplitude_deg:.3g} deg, fault seed {SEED}; definitions in '
            '`tether_hil/analysis/robustness.py`.\n\n'
            f'| case | damps phi | fitted decay [rad^-2/orbit] | slowdown (nominal / fitted) | '
            f'orbits to A <= {target_deg:g} deg | {box} | final A [deg] | last orbit max '
            '\\|theta~\\| [deg], \\|l - l*\\| [m] | -T range [N] | clamped |\n'
            '|---|---|---|---|---|---|---|---|---|---|\n')
    lines = [f'| {r.case} | not run: {r.refused} |' + ' - |' * 8 if r.refused else
             f'| {r.case} | '
             f'{_verdict(r)} | '
             f'{_cell(r.fitted_decay_per_orbit, ".4g", r.station_kept)} | '
             f'{_cell(r.slowdown, ".3g", r.station_kept)} | '
             f'{_cell(r.orbits_to_target, ".1f", r.station_kept)} | '
             f'{_box(r, bound)} | '
             f'{r.final_amplitude_deg:.3g} | {r.theta_last_deg:.3g}, {r.length_last_m:.4g} | '
             f'{r.tension_min_N:.1f}..{r.tension_max_N:.1f} | '
             f'{r.clamped_fraction:.1%} |' for r in rows]
    return head + '\n'.join(lines) + '\n'
