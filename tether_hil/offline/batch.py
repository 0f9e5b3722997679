"""Many closed-loop runs at once: the offline simulator on arrays (Monte Carlo, tuning).

Each step mirrors :func:`tether_hil.offline.loop.simulate` for every trajectory: the law
(:class:`tether_controller.law.LawBank`, mirroring ``TensionLaw.command``), the actuator
clamp of ``TensionLimits.clamp`` and the RK4 zero-order hold of
:class:`tether_sim.integrator.ZohIntegrator` (same substeps, same operations) on
:func:`tether_sim.model.rhs` with ``fn=numpy``. IEEE arithmetic is the same elementwise,
but numpy's sin and cos may differ from libm's in the last bit, so a batch trajectory
follows the scalar one to ~1e-12 rather than bit for bit (``test/unit/test_beyond.py``).

Rows may simulate different systems (a dispersed campaign: each row's law derived for its
own, or for the nominal one: a model error), and carry injected faults through
:class:`tether_sim.faults.FaultBank`, the plant's own fault code on arrays
(``test/unit/test_campaign.py``).

A trajectory that reaches a singular state (|phi| >= 85 deg), l <= 0, a non-finite state
or a non-finite tension stops there on its own: it leaves the active set (a mask, never a
NaN carried forward) with its failure step and reason; the others go on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from tether_controller.law import LawBank, remainder_array
from tether_hil.offline.metrics import measured_system
from tether_hil.offline.trajectory import Progress
from tether_rig.errors import ConfigError
from tether_sim.faults import FaultBank, FaultConfig
from tether_sim.integrator import rk4_hold, substeps_for
from tether_sim.model import (LENGTH, OMEGA_PHI, PHI, PHI_LIMIT, STATE_NAMES, THETA, TetherSystem,
                              check_state, model_error)
from tether_sim.params import PlantConfig
from tether_sim.plant import NS_PER_S

FAILURES = ('none', 'singular phi', 'length <= 0', 'non-finite state', 'non-finite tension')
NONE, SINGULAR, LENGTH_GONE, NON_FINITE, BAD_TENSION = range(len(FAILURES))


@dataclass(frozen=True)
class Batch:
    """n closed-loop runs of ``steps`` control periods (see :func:`run_batch`)."""

    steps: int
    sample_orbits: np.ndarray  # (K,) time of each amplitude sample [orbits]; (n, K) when
    # the rows simulate different systems (orbit periods)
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
              progress: Optional[Progress] = None,
              systems: Optional[Sequence[TetherSystem]] = None,
              faults: Optional[Sequence[FaultConfig]] = None) -> Batch:
    """Run trajectory i from its equilibrium + ``offsets[i]`` under ``bank`` row i.

    ``systems``: the system row i simulates (default: ``config.system`` for every row),
    its truth: where it is not the one its law was derived for (a model error), the row
    is measured as :func:`tether_hil.offline.metrics.measured_system` says; the rows must
    need the same RK4
    substeps (:func:`tether_sim.integrator.substeps_for`). ``faults``: row i's injected
    faults (:class:`tether_sim.faults.FaultBank`, the plant's own code: the law then sees
    the measured state, answered as :func:`tether_controller.safe.safe_command` answers
    it, and the command path holds the tension); None: no fault, whatever ``config.faults``.
    The other settings (control period, band) are ``config``'s.

    The amplitude is sampled every ``sample_every`` steps (and at the start); the tail
    maxima cover the states of the last ``tail_steps`` steps. ValueError for a bad initial
    state (as the plant raises), naming its row.
    """
    offsets = np.asarray(offsets, dtype=float)
    n = offsets.shape[0]
    if offsets.shape != (n, len(STATE_NAMES)) or bank.which.shape != (n,):
        raise ConfigError(f'offsets {offsets.shape} and bank ({bank.which.size} rows) must '
                          f'be ({n}, {len(STATE_NAMES)}) and ({n},)')
    systems = (config.system,) * n if systems is None else tuple(systems)
    if len(systems) != n or (faults is not None and len(faults) != n):
        raise ConfigError(f'systems ({len(systems)}) and faults must have one entry per '
                          f'trajectory ({n})')
    # row i is measured in its truth about its law's station (a model error: another system)
    keys = list(zip(bank.which.tolist(), systems))
    measure = {(w, sys_): measured_system(sys_, bank.laws[w]) for w, sys_ in set(keys)}
    for w, sys_ in measure:
        model_error(sys_, bank.laws[w].system)  # refuses only a split equilibrium
    if steps < 1 or sample_every < 1 or not 0 <= tail_steps <= steps:
        raise ConfigError(f'steps = {steps}, sample_every = {sample_every}, tail_steps = '
                          f'{tail_steps}: need steps >= 1, sample_every >= 1, '
                          '0 <= tail_steps <= steps')
    period_ns = round(config.control_period * NS_PER_S)
    period = period_ns / NS_PER_S  # as the plant holds it
    distinct = tuple(dict.fromkeys(systems))
    counts = {substeps_for(sys_, period) for sys_ in distinct}
    if len(counts) > 1:
        raise ConfigError(f'the systems need {sorted(counts)} RK4 substeps per period: run '
                          'the rows of each count in their own batch')
    substeps = counts.pop()
    h = period / substeps
    eq = np.array([sys_.equilibrium_state() for sys_ in systems])
    x0 = eq + offsets
    for i, x in enumerate(x0):
        check_state(x, f'initial state {i} (equilibrium + offsets[{i}])')
    # per row: a number when every row simulates one system (as the scalar plant)
    rows = {'r0': [s_.orbit_radius for s_ in systems], 'om': [s_.orbit_rate for s_ in systems],
            'inv_mass': [1.0 / s_.subsatellite_mass for s_ in systems],
            'theta_eq': eq[:, THETA],
            'ls': [measure[key][0].nominal_length for key in keys],
            'a1': [measure[key][1] for key in keys],
            'nominal': [-s_.nominal_tension_magnitude() for s_ in systems]}
    per_row = {name: np.asarray(v, dtype=float) for name, v in rows.items()}
    one = {name: float(v[0]) for name, v in per_row.items()} \
        if len(distinct) == 1 and len(set(measure.values())) == 1 else None
    path = None if faults is None \
        else FaultBank(faults, period_ns, per_row['nominal'], config.limits)

    samples = range(0, steps + 1, sample_every)
    amplitude = np.full((n, len(samples)), np.nan)
    amplitude[:, 0] = np.hypot(x0[:, PHI], x0[:, OMEGA_PHI] / per_row['a1'])
    out = {name: np.full(n, init) for name, (init, _) in _REDUCTIONS.items()}
    failed_at = np.full(n, -1)
    failure = np.full(n, NONE)
    final = x0.copy()
    active = np.arange(n)
    acc = {name: v.copy() for name, v in out.items()}  # the active rows' reductions
    s = tuple(x0[:, j].copy() for j in range(len(STATE_NAMES)))
    seen = s if path is None else path.measure(s)  # what the law sees
    p = per_row if one is None else one  # the active rows' constants
    report_every = max(1, steps // 200)
    with np.errstate(all='ignore'):  # a failing row's intermediate values are masked out
        for k in range(steps):
            tension, clamped = bank.command(seen)
            if path is not None:
                tension, clamped = _safe(seen, tension, clamped, p['nominal'])
                tension, _, _ = path.command_path(tension, k * period_ns)
            good_t = np.isfinite(tension)
            a = np.where(good_t, tension, 0.0) * p['inv_mass']
            x = rk4_hold(s, a, h, substeps, p['r0'], p['om'], np)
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
                if one is None:
                    p = {name: v[active] for name, v in per_row.items()}
                if path is not None:
                    path = path.take(ok)
                if not active.size:
                    break
            s = x
            seen = s if path is None else path.measure(s)
            values = {'tension_min': -tension, 'tension_max': -tension,
                      'clamped_steps': clamped}
            if k >= steps - tail_steps or (k + 1) % sample_every == 0:
                amp = np.hypot(s[PHI], s[OMEGA_PHI] / p['a1'])
                if (k + 1) % sample_every == 0:
                    amplitude[active, (k + 1) // sample_every] = amp
                if k >= steps - tail_steps:
                    values |= {'tail_amplitude_max': amp, 'tail_length_max': np.abs(
                        s[LENGTH] - p['ls']), 'tail_theta_max': np.abs(remainder_array(
                            s[THETA] - p['theta_eq'], 2.0 * math.pi))}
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
    orbit_period = np.array([sys_.orbit_period for sys_ in systems])[:, None] \
        if one is None else systems[0].orbit_period
    return Batch(steps=steps, sample_orbits=np.array(samples) * period / orbit_period,
                 amplitude=amplitude, failed_at=failed_at, failure=failure, final=final,
                 **out)


def _safe(seen, tension: np.ndarray, clamped: np.ndarray, nominal
          ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tether_controller.safe.safe_command` on arrays: a measured state that is not
    finite, at the singular phi or with l <= 0, or a non-finite tension, gets the nominal
    tension (unclamped)."""
    fail_safe = (~np.logical_and.reduce([np.isfinite(xi) for xi in seen])
                 | (np.abs(seen[PHI]) >= PHI_LIMIT) | (seen[LENGTH] <= 0.0)
                 | ~np.isfinite(tension))
    return np.where(fail_safe, nominal, tension), clamped & ~fail_safe
