"""``tether-hil robustness``: how the law copes with each injected fault, as a Markdown table.

Each case runs :func:`tether_hil.offline.loop.simulate` (the plant's own fault code, see
:mod:`tether_sim.faults`) from the params file with one fault added on top of the file's own
settings, all with ``fault_seed`` = ``SEED``. Columns, from the true states:

* damps phi: the final amplitude A = sqrt(phi^2 + (omega_phi / a1)^2) is below half the
  initial one while the station is kept: over the last orbit |theta~| <= ``THETA_HELD_DEG``
  and |l - l*| <= ``LENGTH_HELD`` l* (else "no, in-plane lost": phi may shrink while the
  tether winds round or reels out, which is no damping);
* last-orbit max |theta~| [deg] and |l - l*| [m];
* fitted decay: the least-squares slope of 1/A^2 [rad^-2 per orbit] over the run, and the
  nominal case's slope divided by it ("x slower"; below 1: faster);
* orbits to A <= target: the first time the amplitude falls to ``target_deg``;
* where the in-plane loop was lost, neither the decay nor the orbits to target mean
  anything: they are None ("-" in the table);
* the range of the applied tension -T [N] and the share of clamped commands.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from tether_controller.law import TensionLaw
from tether_hil.offline.engine import Engine, EngineSettings, Report
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import amplitude, fitted_decay_per_orbit
from tether_hil.offline.trajectory import Trajectory
from tether_rig.errors import ConfigError
from tether_sim.model import LENGTH, PHI_LIMIT, THETA
from tether_sim.params import PlantConfig

SEED = 1
THETA_HELD_DEG = 5.0
LENGTH_HELD = 0.05  # of l*
NOISE_LEVELS = (1e-3, 1e-2, 3e-2)  # std as a share of each channel's scale (see noise_std)
DROP_PROBABILITY = 0.1
DELAYS = (1, 2, 3, 4, 5)  # control periods
LAGS_S = (10.0, 30.0, 100.0, 300.0)  # actuator time constants [s]
RATE_LIMITS = (0.1, 0.02)  # [N/s], with the 30 s lag


@dataclass(frozen=True)
class Case:
    name: str
    changes: dict  # FaultConfig fields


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


def noise_std(config: PlantConfig, level: float) -> tuple[float, ...]:
    """level x (1 rad, Omega, 1 rad, Omega, l*, l* Omega): phi, omega_phi, ..., v."""
    sys_ = config.system
    omega, ls = sys_.orbit_rate, sys_.nominal_length
    return tuple(level * s for s in (1.0, omega, 1.0, omega, ls, ls * omega))


def cases(config: PlantConfig) -> list[Case]:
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
    return out


def row(name: str, traj: Trajectory, law: TensionLaw, config: PlantConfig,
        nominal_slope: Optional[float], target_deg: float) -> Row:
    amp = amplitude(traj.states, law.a1)
    orbits = traj.stamps_ns / 1e9 / config.system.orbit_period
    slope = fitted_decay_per_orbit(traj.stamps_ns, traj.states, law.a1,
                                   config.system.orbit_period)
    below = np.flatnonzero(amp <= math.radians(target_deg))
    last = orbits >= orbits[-1] - 1.0
    theta_eq = config.system.equilibrium_state()[THETA]
    theta = math.degrees(float(np.max(np.abs(np.remainder(
        traj.states[last, THETA] - theta_eq + math.pi, 2.0 * math.pi) - math.pi))))
    length = float(np.max(np.abs(traj.states[last, LENGTH] - config.system.nominal_length)))
    kept = theta <= THETA_HELD_DEG and length <= LENGTH_HELD * config.system.nominal_length
    slowdown = (nominal_slope if nominal_slope is not None else slope) / slope
    return Row(name, bool(amp[-1] < 0.5 * amp[0]) and kept, slope if kept else None,
               slowdown if kept else None, kept, theta, length,
               float(orbits[below[0]]) if below.size and kept else None,
               math.degrees(amp[0]), math.degrees(amp[-1]),
               float(np.min(-traj.applied)), float(np.max(-traj.applied)),
               float(np.mean(traj.clamped)))


def check_target(target_deg: float) -> None:
    """ConfigError unless an amplitude can cross ``target_deg``."""
    if not 0.0 < target_deg < math.degrees(PHI_LIMIT):
        raise ConfigError(f'target_deg = {target_deg!r}: must be in '
                          f'(0, {math.degrees(PHI_LIMIT):g}) deg')


def robustness(config: PlantConfig, law: TensionLaw, orbits: float, target_deg: float = 2.0,
               engine: Optional[Engine] = None, report: Optional[Report] = None) -> list[Row]:
    """One row per case of :func:`cases`, each case a task (a scalar :func:`simulate`) on
    ``engine`` (default: in this process), ``report(done, total)`` as they complete."""
    steps = steps_for_orbits(config, orbits)
    check_target(target_deg)
    all_cases = cases(config)
    tasks = [(dataclasses.replace(config, faults=dataclasses.replace(
        config.faults, seed=SEED, **case.changes)), law, steps) for case in all_cases]
    trajectories = (engine or Engine(EngineSettings())).run(simulate, tasks, report)
    rows: list[Row] = []
    for case, traj in zip(all_cases, trajectories):
        rows.append(row(case.name, traj, law, config,
                        rows[0].fitted_decay_per_orbit if rows else None, target_deg))
    return rows


def _cell(value: Optional[float], spec: str, kept: bool, absent: str = 'never') -> str:
    """A number of the table; '-' where the in-plane loop was lost."""
    if not kept:
        return '-'
    return absent if value is None else format(value, spec)


def markdown(rows: list[Row], orbits: float, target_deg: float, source: str) -> str:
    head = (f'# Robustness to injected faults\n\nProduced by `tether-hil robustness '
            f'--params-file {source} --orbits {orbits:g}`: {orbits:g} orbits from A0 = '
            f'{rows[0].initial_amplitude_deg:.3g} deg, fault seed {SEED}; definitions in '
            '`tether_hil/analysis/robustness.py`.\n\n'
            f'| case | damps phi | fitted decay [rad^-2/orbit] | slowdown (nominal / fitted) | '
            f'orbits to A <= {target_deg:g} deg | final A [deg] | last orbit max '
            '\\|theta~\\| [deg], \\|l - l*\\| [m] | -T range [N] | clamped |\n'
            '|---|---|---|---|---|---|---|---|---|\n')
    lines = [f'| {r.case} | '
             f'{"yes" if r.damps else "no" if r.station_kept else "no, in-plane lost"} | '
             f'{_cell(r.fitted_decay_per_orbit, ".4g", r.station_kept)} | '
             f'{_cell(r.slowdown, ".3g", r.station_kept)} | '
             f'{_cell(r.orbits_to_target, ".1f", r.station_kept)} | '
             f'{r.final_amplitude_deg:.3g} | {r.theta_last_deg:.3g}, {r.length_last_m:.4g} | '
             f'{r.tension_min_N:.1f}..{r.tension_max_N:.1f} | '
             f'{r.clamped_fraction:.1%} |' for r in rows]
    return head + '\n'.join(lines) + '\n'
