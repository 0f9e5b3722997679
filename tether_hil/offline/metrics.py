"""What a trajectory shows: the out-of-plane amplitude, the orbits to a target, the fitted
decay of 1/A^2 against the law's prediction, and the run summary of ``simulate`` and
``run``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional, Union

import numpy as np

from tether_controller.law import TensionLaw
from tether_controller.law.transcription import OptimalSettings, amplitude, terminal_mask
from tether_controller.params import ControllerConfig
from tether_hil.offline.trajectory import Trajectory
from tether_rig.errors import ConfigError
from tether_sim.model import (LENGTH, LENGTH_RATE, OMEGA_PHI, PHI, THETA, TetherSystem,
                              model_error, taylor2)
from tether_sim.params import PlantConfig
from tether_sim.plant import NS_PER_S


__all__ = ['amplitude', 'orbits_to', 'orbits_to_terminal', 'summarize', 'measured_in',
           'measured_system']

AnySystem = Union[PlantConfig, ControllerConfig, TetherSystem]


def _system(config: AnySystem) -> TetherSystem:
    return config if isinstance(config, TetherSystem) else config.system


def measured_system(truth: Optional[TetherSystem], law: TensionLaw
                    ) -> tuple[TetherSystem, float]:
    """The system a run's true states are measured in, and its a1 [rad/s]: the law's own
    without a model error (``truth`` None or the law's); with one, the plant's physics
    ``truth`` about the station the law holds (its l*: the plant's own l* is only where its
    tether starts)."""
    if truth is None or truth == law.system:
        return law.system, law.a1
    system = dataclasses.replace(truth, nominal_length=law.system.nominal_length)
    return system, math.sqrt(-taylor2(system)[1][OMEGA_PHI, PHI])


def measured_in(traj: Trajectory, law: TensionLaw) -> tuple[TetherSystem, float]:
    """:func:`measured_system` of a run (its plant's ``truth``)."""
    return measured_system(traj.truth, law)


def theta_offset_deg(states: np.ndarray, config: AnySystem) -> np.ndarray:
    """theta - theta_eq wrapped to [-180, 180) deg (``config``: the system, or any config
    of it)."""
    theta_eq = _system(config).equilibrium_state()[THETA]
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


def orbits_to_terminal(traj: Trajectory, config: AnySystem, a1: float,
                       settings: OptimalSettings = OptimalSettings()) -> Optional[float]:
    """The first time [orbits] from which every state of ``traj`` to its end meets the
    terminal condition of ``settings`` (None: its last state does not): any run measured
    as the optimum is, so a law's figure and the bound compare like for like (``config``:
    the system, or any config of it)."""
    system = _system(config)
    inside = terminal_mask(traj.states, system, settings, a1)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    first = int(outside[-1]) + 1 if outside.size else 0
    return float(traj.stamps_ns[first] / NS_PER_S / system.orbit_period)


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
# The centre-manifold analysis' predictions, and the run measured against them: law pump's
# wave is outside that analysis (its lambda is the linear part's), so it makes none of them.
PREDICTION_KEYS = ('lambda', 'predicted_decay_per_orbit', 'fitted_over_predicted')


def predicts_decay(law: TensionLaw) -> bool:
    """Whether the law's lambda and predicted decay describe its runs (all but pump and
    mpc, whose bang-bang is outside the centre-manifold analysis)."""
    return law.pump is None and law.config.law != 'mpc'


def summarize(traj: Trajectory, law: TensionLaw) -> dict:
    """The stable summary keys shared by ``simulate`` and ``run`` (``bag info`` reads only
    the bag's summary section and records, not this).

    Besides the decay and the tension range: ``orbits_to_1deg``, the first time [orbits]
    from which A stays <= 1 deg to the end of the run (:func:`orbits_to`; None when the
    run ends above 1 deg), ``orbits_to_target``, the same for the optimum's terminal box
    (:func:`orbits_to_terminal`), and the in-plane maxima over the run's true states,
    ``theta_max_deg`` (max |theta~|), ``length_offset_max`` (max |l - l*| [m]),
    ``length_offset_max_fraction`` (the same over l*) and ``length_rate_max`` (max |v|
    [m/s]), and ``model_error`` (None, or the plant's truth / the law's model - 1 of each
    constant that differs: the figures are then the truth's, :func:`measured_in`; the
    prediction stays the model's).

    Law pump's summary has no ``PREDICTION_KEYS`` (:func:`predicts_decay`).
    For law scheduled three keys are renamed (``SCHEDULED_KEYS``): its predicted decay of
    1/A^2 holds only below the knee amplitude (n_bar = n_bar_max), the slope fitted to 1/A^2
    over the run is a mean over an exponential decay, and the ratio compares the run with
    the schedule's averaged prediction (:func:`amplitude_clock`), not those two numbers.
    """
    summary = _summary(traj, law)
    if not predicts_decay(law):
        return {k: v for k, v in summary.items() if k not in PREDICTION_KEYS}
    if law.schedule is None:
        return summary
    return {SCHEDULED_KEYS.get(k, k): v for k, v in summary.items()}


def _summary(traj: Trajectory, law: TensionLaw) -> dict:
    sys_, a1 = measured_in(traj, law)
    amp = amplitude(traj.states, a1)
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
        'fitted_decay_per_orbit': fitted_decay_per_orbit(traj.stamps_ns, traj.states, a1,
                                                         sys_.orbit_period),
        'tension_min_N': float(np.min(-traj.applied)),  # physical tension -T
        'tension_max_N': float(np.max(-traj.applied)),
        'clamped_fraction': float(np.mean(traj.clamped)),
        'orbits_to_1deg': orbits_to(amp, orbits, math.radians(TARGET_DEG)),
        'orbits_to_target': orbits_to_terminal(traj, sys_, a1),
        'theta_max_deg': float(np.max(np.abs(theta_offset_deg(traj.states, sys_)))),
        'length_offset_max': length_offset,
        'length_offset_max_fraction': length_offset / sys_.nominal_length,
        'length_rate_max': float(np.max(np.abs(traj.states[:, LENGTH_RATE]))),
        'fitted_over_predicted': fitted_over_predicted(traj.stamps_ns, traj.states, law),
        'model_error': None if traj.truth is None
        else model_error(traj.truth, law.system) or None,
    }
