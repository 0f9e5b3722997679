"""Offline closed loop: the plant core and the law, stepped exactly as the nodes step them.

The controller sees the measured state (:attr:`Plant.measured`: the sensor faults applied)
and answers with :func:`tether_controller.safe.safe_command`; the plant's command path
applies the command faults. The HIL run sends the same float64 values over DDS, so a
lockstep run reproduces this trajectory bit for bit, faults included (tested in
``test/ros``).
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from typing import Callable, Optional, Union

import numpy as np

from tether_rig.errors import ConfigError
from tether_controller.law import TensionLaw
from tether_controller.params import ControllerConfig
from tether_controller.safe import safe_command
from tether_sim.model import LENGTH, LENGTH_RATE, OMEGA_PHI, PHI, STATE_NAMES, THETA
from tether_sim.plant import NS_PER_S, Plant
from tether_sim.params import PlantConfig

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop run: N steps, N + 1 states."""

    stamps_ns: np.ndarray  # (N + 1,) simulation time of each state [ns]
    states: np.ndarray  # (N + 1, 6) true states in STATE_NAMES order
    commanded: np.ndarray  # (N,) T the controller sent for states[k] [N]
    applied: np.ndarray  # (N,) T the plant held over step k [N]
    clamped: np.ndarray  # (N,) the law asked for more than the band
    measured: Optional[np.ndarray] = None  # (N + 1, 6) what the controller saw; None: states


MIN_STEPS = 2  # three states: the shortest run a decay can be fitted to
MAX_STEPS = 10_000_000  # ~1.2 GB of trajectory offline (121 bytes per step), ~1.3 GB of bag


def steps_for_orbits(config: PlantConfig, orbits: float) -> int:
    """Plant steps (control periods, or physics steps at a ``plant_rate``) in ``orbits``
    orbits; ConfigError outside [MIN_STEPS, MAX_STEPS]."""
    period = config.physics_period
    unit = 'physics steps' if config.plant_rate else 'control periods'
    per_orbit = config.system.orbit_period / period
    if not (isinstance(orbits, (int, float)) and math.isfinite(orbits) and orbits > 0.0):
        raise ConfigError(f'orbits = {orbits!r}: must be a finite number > 0')
    steps = round(orbits * per_orbit)
    if steps < MIN_STEPS:
        raise ConfigError(f'orbits = {orbits:g}: must be at least {MIN_STEPS / per_orbit:.3g} '
                          f'({MIN_STEPS} {unit} of {period:g} s, the '
                          'shortest run a decay can be fitted to)')
    if steps > MAX_STEPS:
        raise ConfigError(f'orbits = {orbits:g}: must be at most {MAX_STEPS / per_orbit:.6g} '
                          f'({MAX_STEPS:,} {unit} of {period:g} s, '
                          'the longest run the tools hold in memory)')
    return steps


def simulate(config: PlantConfig, law: TensionLaw, steps: int,
             progress: Optional[Progress] = None) -> Trajectory:
    """Run ``steps`` control periods of plant + law; RuntimeError if the plant fails."""
    if law.system != config.system:
        raise ConfigError('the law was derived for another system than the plant simulates')
    if config.plant_rate:
        raise ConfigError(f'plant_rate = {config.plant_rate!r} Hz: the offline simulation '
                          'steps once per control period (lockstep); plant_rate is for the '
                          'realtime plant node')
    plant = Plant(config)
    states = np.empty((steps + 1, len(STATE_NAMES)))
    measured = np.empty_like(states)
    commanded, applied = np.empty(steps), np.empty(steps)
    clamped = np.zeros(steps, dtype=bool)
    states[0], measured[0] = plant.state, plant.measured
    report_every = max(1, steps // 200)
    for k in range(steps):
        tension, clamped[k], _ = safe_command(law, plant.measured)
        report = plant.step(tension)
        commanded[k], applied[k] = tension, report.applied_tension
        states[k + 1], measured[k + 1] = plant.state, plant.measured
        if progress is not None and k % report_every == 0:
            progress(k, steps)
    if progress is not None:
        progress(steps, steps)
    stamps = np.arange(steps + 1, dtype=np.int64) * plant.period_ns
    return Trajectory(stamps, states, commanded, applied, clamped, measured)


PROBE_ORBITS = 1.0  # of closed loop run by domain_warnings: a libration and more


def domain_warnings(config: PlantConfig, law: TensionLaw) -> list[str]:
    """Why the initial state lies outside the region the law was derived for (empty: inside).

    The derivation assumes an unsaturated tension near the equilibrium, so two signs that
    the run will not show the law's predicted behaviour: the first command is clamped to
    the band, or the closed loop saturates during its first ``PROBE_ORBITS`` (the whole
    loop is run: the in-plane feedback answers the quadratic term m u~, so an open-loop
    bound on the swing of u~ alone overstates the tension by far). Law pump saturates the
    band by design (bang-bang) and predicts no decay rate: only a failing loop is said.
    """
    config = dataclasses.replace(config, plant_rate=0.0)  # the probe runs lockstep
    x0 = Plant(config).state
    out = []
    saturates = law.pump is not None  # by design: not a sign of leaving the domain
    tension, clamped = law.command(x0)
    if clamped and not saturates:
        out.append(f'initial_offset: the law asks for -T = {-law.tension(x0):.4g} N at the '
                   f'initial state, outside the band [{law.limits.tension_min:g}, '
                   f'{law.limits.tension_max:g}] N, so the loop starts saturated')
    steps = max(MIN_STEPS, round(PROBE_ORBITS * config.system.orbit_period
                                 / config.control_period))
    try:
        probe = simulate(config, law, steps)
    except RuntimeError as err:
        return out + [f'initial_offset: the closed loop fails within {PROBE_ORBITS:g} '
                      f'orbit(s): {err}']
    if probe.clamped.any() and not saturates:
        asked = [-law.tension(x) for x in probe.measured[:-1][probe.clamped]]
        a0 = math.degrees(float(amplitude(probe.states[:1], law.a1)[0]))
        out.append(f'initial_offset: from an out-of-plane amplitude of {a0:.3g} deg the law '
                   f'asks for -T in [{min(asked):.4g}, {max(asked):.4g}] N on '
                   f'{np.mean(probe.clamped):.1%} of the steps of the first '
                   f'{PROBE_ORBITS:g} orbit(s), beyond the band: the law saturates and its '
                   'predicted decay does not hold')
    return out


def amplitude(states: np.ndarray, a1: float) -> np.ndarray:
    """Out-of-plane amplitude A = sqrt(phi^2 + (omega_phi / a1)^2) [rad]."""
    return np.hypot(states[:, PHI], states[:, OMEGA_PHI] / a1)


def theta_offset_deg(states: np.ndarray,
                     config: Union[PlantConfig, ControllerConfig]) -> np.ndarray:
    """theta - theta_eq wrapped to [-180, 180) deg (``config``: any config of the system)."""
    theta_eq = config.system.equilibrium_state()[THETA]
    return np.degrees(np.remainder(states[:, THETA] - theta_eq + math.pi, 2.0 * math.pi)
                      - math.pi)


def orbits_to(amp: np.ndarray, orbits: np.ndarray, target_rad: float) -> Optional[float]:
    """First time [orbits] from which A stays <= target until the end; None if never.

    A run whose amplitude dips below the target and comes back above it has reached it only
    from the last crossing on (None if it ends above); one that starts below gives its
    first sample's time."""
    above = np.flatnonzero(amp > target_rad)
    if above.size == 0:
        return float(orbits[0])
    if above[-1] == amp.size - 1:
        return None
    return float(orbits[above[-1] + 1])


def settled(orbits: np.ndarray, settle_orbits: float = 0.0) -> np.ndarray:
    """Mask of the samples from ``settle_orbits`` after the first one on (time in orbits);
    ValueError if they are too few to fit a rate (3 samples over a time span)."""
    keep = orbits >= orbits[0] + settle_orbits
    kept = orbits[keep]
    if kept.size < 3 or kept[-1] <= kept[0]:
        raise ConfigError('too short a run to fit a decay rate')
    return keep


def fitted_slope(orbits: np.ndarray, amp: np.ndarray, settle_orbits: float = 0.0) -> float:
    """Least-squares slope of 1/A^2 [rad^-2 per orbit] against time in orbits, from
    ``settle_orbits`` after the first sample on (amplitudes ``amp`` [rad])."""
    keep = settled(orbits, settle_orbits)
    return float(np.polyfit(orbits[keep], 1.0 / amp[keep] ** 2, 1)[0])


def fitted_decay_per_orbit(stamps_ns: np.ndarray, states: np.ndarray, a1: float,
                           orbit_period: float, settle_orbits: float = 0.0) -> float:
    """:func:`fitted_slope` of a trajectory's states [rad^-2 per orbit]."""
    return fitted_slope(stamps_ns / NS_PER_S / orbit_period, amplitude(states, a1),
                        settle_orbits)


CLOCK_GRID = 2001  # points of the log-A^2 grid that integrates the amplitude clock


def lambda_at(law: TensionLaw, a2: np.ndarray) -> np.ndarray:
    """lambda of eq. (18) in force at A^2 [rad^2]: the law's own, or for law scheduled
    lambda(n_bar(A^2)), affine in n_bar (eqs. 23-24 are linear in it)."""
    a2 = np.asarray(a2, dtype=float)
    if law.schedule is None:
        return np.full(a2.shape, law.lam)
    slope = law.schedule.lambda_per_n_bar
    return law.lam + slope * (law.schedule.n_bar_array(a2) - law.n_bar)


def amplitude_clock(law: TensionLaw, a2: np.ndarray) -> Optional[np.ndarray]:
    """Predicted time [orbits] to decay to each A^2, up to a constant; None if no decay.

    The averaged reduced dynamics (:mod:`tether_controller.law.derivation`, step 4) is
    d(A^2)/dt = lambda(A^2) a1^3 A^4, so A^2 is reached at clock(A^2) = integral of
    d(s) / (-lambda(s) a1^3 s^2) over [A^2, ...].
    For a constant lambda this is 1 / (A^2 D) with D the predicted decay per orbit, so the
    slope of clock(A^2(t)) against t in orbits is (fitted slope of 1/A^2) / D; law
    scheduled is integrated on a log grid (``CLOCK_GRID``) over the range of ``a2``. None
    when lambda >= 0 somewhere in that range (the schedule's n_bar = 0 fallback may be).
    """
    a2 = np.asarray(a2, dtype=float)
    period = 2.0 * math.pi / law.system.orbit_rate
    if law.schedule is None:
        return None if not law.lam < 0.0 else 1.0 / (a2 * law.predicted_decay_per_orbit)
    grid = np.geomspace(np.min(a2), np.max(a2), CLOCK_GRID)
    lam = lambda_at(law, grid)
    if not np.all(lam < 0.0):
        return None
    rate = 1.0 / (-lam * law.a1 ** 3 * grid * period)  # d clock / d ln(A^2) [orbits]
    steps = 0.5 * (rate[1:] + rate[:-1]) * np.diff(np.log(grid))
    clock = np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])
    return np.interp(np.log(a2), np.log(grid), clock)


def fitted_over_predicted(stamps_ns: np.ndarray, states: np.ndarray, law: TensionLaw,
                          settle_orbits: float = 0.0) -> Optional[float]:
    """Least-squares slope of the amplitude clock against time in orbits, from
    ``settle_orbits`` on: 1 when the run decays as predicted (None: no decay predicted)."""
    orbits = stamps_ns / NS_PER_S / law.system.orbit_period
    keep = settled(orbits, settle_orbits)
    clock = amplitude_clock(law, amplitude(states[keep], law.a1) ** 2)
    return None if clock is None else float(np.polyfit(orbits[keep], clock, 1)[0])


SCHEDULED_KEYS = {  # law scheduled: its 1/A^2 does not grow linearly, so say what each is
    'predicted_decay_per_orbit': 'predicted_decay_per_orbit_below_knee',
    'fitted_decay_per_orbit': 'fitted_mean_slope_of_inverse_A2_per_orbit',
    'fitted_over_predicted': 'fitted_over_predicted_schedule_clock',
}


TARGET_DEG = 1.0  # the amplitude of the summary's orbits_to_1deg [deg]


def summarize(traj: Trajectory, law: TensionLaw) -> dict:
    """The stable summary keys shared by ``simulate`` and ``run`` (``bag info`` reads only
    the bag's summary section and records, not this).

    Besides the decay and the tension range: ``orbits_to_1deg``, the first time [orbits]
    from which A stays <= 1 deg to the end of the run (:func:`orbits_to`; None when the
    run ends above 1 deg), and the in-plane maxima over the run's true states,
    ``theta_max_deg`` (max |theta~|), ``length_offset_max`` (max |l - l*| [m]),
    ``length_offset_max_fraction`` (the same over l*) and ``length_rate_max`` (max |v|
    [m/s]).

    For law scheduled three keys are renamed (``SCHEDULED_KEYS``): its predicted decay of
    1/A^2 holds only below the knee amplitude (n_bar = n_bar_max), the slope fitted to 1/A^2
    over the run is a mean over an exponential decay, and the ratio compares the run with
    the schedule's averaged prediction (:func:`amplitude_clock`), not those two numbers.
    """
    summary = _summary(traj, law)
    if law.schedule is None:
        return summary
    return {SCHEDULED_KEYS.get(k, k): v for k, v in summary.items()}


def _summary(traj: Trajectory, law: TensionLaw) -> dict:
    sys_ = law.system
    amp = amplitude(traj.states, law.a1)
    orbits = traj.stamps_ns / NS_PER_S / sys_.orbit_period
    length_offset = float(np.max(np.abs(traj.states[:, LENGTH] - sys_.nominal_length)))
    return {
        'law': law.config.law,
        'equilibrium': sys_.equilibrium,
        'steps': int(traj.commanded.size),
        'orbits': float(orbits[-1]),
        'lambda': law.lam,
        'initial_amplitude_deg': math.degrees(amp[0]),
        'final_amplitude_deg': math.degrees(amp[-1]),
        'predicted_decay_per_orbit': law.predicted_decay_per_orbit,
        'fitted_decay_per_orbit': fitted_decay_per_orbit(traj.stamps_ns, traj.states, law.a1,
                                                         sys_.orbit_period),
        'tension_min_N': float(np.min(-traj.applied)),  # physical tension -T
        'tension_max_N': float(np.max(-traj.applied)),
        'clamped_fraction': float(np.mean(traj.clamped)),
        'orbits_to_1deg': orbits_to(amp, orbits, math.radians(TARGET_DEG)),
        'theta_max_deg': float(np.max(np.abs(theta_offset_deg(traj.states, law.config)))),
        'length_offset_max': length_offset,
        'length_offset_max_fraction': length_offset / sys_.nominal_length,
        'length_rate_max': float(np.max(np.abs(traj.states[:, LENGTH_RATE]))),
        'fitted_over_predicted': fitted_over_predicted(traj.stamps_ns, traj.states, law),
    }


def terminal_progress(label: str, stream=None, unit: str = 'steps') -> Optional[Progress]:
    """A progress line on a terminal (None when not a TTY, so logs stay clean)."""
    stream = sys.stderr if stream is None else stream
    if not stream.isatty():
        return None
    last = [0.0]

    def show(done: int, total: int) -> None:
        now = time.monotonic()
        if done < total and now - last[0] < 0.25:
            return
        last[0] = now
        stream.write(f'\r{label}: {100.0 * done / total:5.1f} % ({done}/{total} {unit})')
        if done == total:
            stream.write('\n')
        stream.flush()
    return show
