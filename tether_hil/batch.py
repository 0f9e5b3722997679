"""Many closed-loop runs at once: the offline simulator on arrays (Monte Carlo, tuning).

Each step mirrors :func:`tether_hil.simulate.simulate` for every trajectory: the law
(:class:`tether_controller.law.LawBank`, mirroring ``TensionLaw.command``), the actuator
clamp of ``TensionLimits.clamp`` and the RK4 zero-order hold of
:class:`tether_sim.integrator.ZohIntegrator` (same substeps, same operations) on
:func:`tether_sim.model.rhs` with ``fn=numpy``. IEEE arithmetic is the same elementwise,
but numpy's sin and cos may differ from libm's in the last bit, so a batch trajectory
follows the scalar one to ~1e-12 rather than bit for bit (``test/unit/test_beyond.py``).

A trajectory that reaches a singular state (|phi| >= 85 deg), l <= 0, a non-finite state
or a non-finite tension stops there on its own: it leaves the active set (a mask, never a
NaN carried forward) with its failure step and reason; the others go on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from tether_rig.errors import ConfigError
from tether_controller.law import LawBank, remainder_array
from tether_hil.simulate import Progress
from tether_sim.integrator import rk4_hold, substeps_for
from tether_sim.model import (LENGTH, OMEGA_PHI, PHI, PHI_LIMIT, STATE_NAMES, THETA,
                              check_state)
from tether_sim.params import PlantConfig
from tether_sim.plant import NS_PER_S

FAILURES = ('none', 'singular phi', 'length <= 0', 'non-finite state', 'non-finite tension')
NONE, SINGULAR, LENGTH_GONE, NON_FINITE, BAD_TENSION = range(len(FAILURES))


@dataclass(frozen=True)
class Batch:
    """n closed-loop runs of ``steps`` control periods (see :func:`run_batch`)."""

    steps: int
    sample_orbits: np.ndarray  # (K,) time of each amplitude sample [orbits]
    amplitude: np.ndarray  # (n, K) A [rad]; NaN from a trajectory's failure on (no data)
    failed_at: np.ndarray  # (n,) step whose result failed, -1 if the run completed
    failure: np.ndarray  # (n,) index into FAILURES
    final: np.ndarray  # (n, 6) the last valid state
    tension_min: np.ndarray  # (n,) smallest applied -T [N]
    tension_max: np.ndarray  # (n,) largest applied -T [N]
    clamped_steps: np.ndarray  # (n,) steps whose command was clamped
    tail_amplitude_max: np.ndarray  # (n,) max A over the last tail_steps states [rad]
    tail_theta_max: np.ndarray  # (n,) max |theta~| over them [rad]
    tail_length_max: np.ndarray  # (n,) max |l~| over them [m]

    @property
    def completed(self) -> np.ndarray:
        return self.failed_at < 0


_REDUCTIONS = {  # name: (initial value, combine)
    'tension_min': (math.inf, np.minimum), 'tension_max': (-math.inf, np.maximum),
    'clamped_steps': (0, np.add), 'tail_amplitude_max': (0.0, np.maximum),
    'tail_theta_max': (0.0, np.maximum), 'tail_length_max': (0.0, np.maximum),
}


def run_batch(config: PlantConfig, bank: LawBank, offsets: np.ndarray, steps: int,
              sample_every: int = 1, tail_steps: int = 0,
              progress: Optional[Progress] = None) -> Batch:
    """Run trajectory i from equilibrium + ``offsets[i]`` under ``bank`` row i.

    The amplitude is sampled every ``sample_every`` steps (and at the start); the tail
    maxima cover the states of the last ``tail_steps`` steps. ValueError for a bad initial
    state (as the plant raises), naming its row.
    """
    sys_ = config.system
    offsets = np.asarray(offsets, dtype=float)
    n = offsets.shape[0]
    if offsets.shape != (n, len(STATE_NAMES)) or bank.which.shape != (n,):
        raise ConfigError(f'offsets {offsets.shape} and bank ({bank.which.size} rows) must '
                          f'be ({n}, {len(STATE_NAMES)}) and ({n},)')
    if bank.laws[0].system != sys_:
        raise ConfigError('the laws were derived for another system than the plant simulates')
    if steps < 1 or sample_every < 1 or not 0 <= tail_steps <= steps:
        raise ConfigError(f'steps = {steps}, sample_every = {sample_every}, tail_steps = '
                          f'{tail_steps}: need steps >= 1, sample_every >= 1, '
                          '0 <= tail_steps <= steps')
    eq = sys_.equilibrium_state()
    x0 = eq + offsets
    for i, x in enumerate(x0):
        check_state(x, f'initial state {i} (equilibrium + offsets[{i}])')
    period = round(config.control_period * NS_PER_S) / NS_PER_S  # as the plant holds it
    substeps = substeps_for(sys_, period)
    h = period / substeps
    r0, om, inv_mass = sys_.orbit_radius, sys_.orbit_rate, 1.0 / sys_.subsatellite_mass
    theta_eq, ls, a1 = eq[THETA], sys_.nominal_length, bank.laws[0].a1

    samples = range(0, steps + 1, sample_every)
    amplitude = np.full((n, len(samples)), np.nan)
    amplitude[:, 0] = np.hypot(x0[:, PHI], x0[:, OMEGA_PHI] / a1)
    out = {name: np.full(n, init) for name, (init, _) in _REDUCTIONS.items()}
    failed_at = np.full(n, -1)
    failure = np.full(n, NONE)
    final = x0.copy()
    active = np.arange(n)
    acc = {name: v.copy() for name, v in out.items()}  # the active rows' reductions
    s = tuple(x0[:, j].copy() for j in range(len(STATE_NAMES)))
    report_every = max(1, steps // 200)
    with np.errstate(all='ignore'):  # a failing row's intermediate values are masked out
        for k in range(steps):
            tension, clamped = bank.command(s)
            good_t = np.isfinite(tension)
            a = np.where(good_t, tension, 0.0) * inv_mass
            x = rk4_hold(s, a, h, substeps, r0, om, np)
            finite = np.logical_and.reduce([np.isfinite(xi) for xi in x])
            code = np.select([~good_t, ~finite, np.abs(x[PHI]) >= PHI_LIMIT,
                              x[LENGTH] <= 0.0],
                             [BAD_TENSION, NON_FINITE, SINGULAR, LENGTH_GONE], NONE)
            ok = code == NONE
            if not ok.all():
                bad = ~ok
                gone = active[bad]
                failed_at[gone], failure[gone] = k, code[bad]
                for name, values in acc.items():
                    out[name][gone] = values[bad]
                final[gone] = np.column_stack([si[bad] for si in s])
                active, bank = active[ok], bank.take(ok)
                acc = {name: values[ok] for name, values in acc.items()}
                x, tension, clamped = tuple(xi[ok] for xi in x), tension[ok], clamped[ok]
                if not active.size:
                    break
            s = x
            values = {'tension_min': -tension, 'tension_max': -tension,
                      'clamped_steps': clamped}
            if k >= steps - tail_steps or (k + 1) % sample_every == 0:
                amp = np.hypot(s[PHI], s[OMEGA_PHI] / a1)
                if (k + 1) % sample_every == 0:
                    amplitude[active, (k + 1) // sample_every] = amp
                if k >= steps - tail_steps:
                    values |= {'tail_amplitude_max': amp, 'tail_length_max': np.abs(
                        s[LENGTH] - ls), 'tail_theta_max': np.abs(remainder_array(
                            s[THETA] - theta_eq, 2.0 * math.pi))}
            for name, v in values.items():
                acc[name] = _REDUCTIONS[name][1](acc[name], v)
            if progress is not None and k % report_every == 0:
                progress(k, steps)
    for name, values in acc.items():
        out[name][active] = values
    if active.size:
        final[active] = np.column_stack(s)
    if progress is not None:
        progress(steps, steps)
    return Batch(steps=steps, sample_orbits=np.array(samples) * period / sys_.orbit_period,
                 amplitude=amplitude, failed_at=failed_at, failure=failure, final=final,
                 **out)
