"""``tether-hil compare``: one initial condition under every law, on the full model.

The laws (:func:`comparison_configs`), all from one params file's physics and controller
section: ``linear`` (its poles, u~ = 0), ``rupp`` (default or given rupp_a, rupp_b),
``centre_manifold`` (the file's law, or its centre_manifold variant), ``tuned``
(``tether-hil tune`` run here, or a given tuned file), ``scheduled`` and ``pump``. Each runs with
:func:`tether_hil.offline.loop.simulate`, the code path a lockstep HIL run reproduces bit for
bit, from the file's initial offset.

The anchor: the time-optimal run (:func:`tether_hil.analysis.optimal.time_optimal`, to A <= 1 deg
with the in-plane terminal condition, re-simulated by the plant) is the first row and a black
curve, and every row is also measured to the optimum's terminal condition
(``orbits_to_target``: A <= 1 deg with the in-plane motion back at station keeping, held to the
end of the run), whose ratio to the optimum's is ``ratio_to_optimal``.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from tether_controller.law import TensionLaw, derive
from tether_controller.params import ControllerConfig
from tether_hil.analysis.optimal import OptimalSettings, orbits_to_terminal, time_optimal
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import (amplitude, fitted_over_predicted, orbits_to,
                                        predicts_decay, summarize, theta_offset_deg)
from tether_hil.offline.trajectory import Progress, Trajectory
from tether_rig.errors import ConfigError, SolverError
from tether_sim.model import LENGTH
from tether_sim.params import PlantConfig
from tether_sim.plant import NS_PER_S

LAW_ORDER = ('linear', 'rupp', 'centre_manifold', 'tuned', 'scheduled', 'pump')
OPTIMAL = 'time-optimal'  # the anchor row
TARGET_DEG = 1.0
# the optimum's target, which every row is also measured to: A <= 1 deg with the in-plane
# motion back at station keeping (optimal.OptimalSettings' terminal condition)
TARGET = OptimalSettings(target_deg=TARGET_DEG)


def comparison_configs(base: ControllerConfig,
                       tuned: Optional[ControllerConfig]) -> dict[str, ControllerConfig]:
    """The configurations compared, keyed by LAW_ORDER (``tuned`` omitted when None)."""
    out = {law: base if base.law == law else base.with_law(law)
           for law in ('linear', 'rupp', 'centre_manifold', 'scheduled')}
    # pump's in-plane gains while pumping are its own (chosen with its wave), not the file's
    out['pump'] = (base if base.law == 'pump'
                   else base.with_law('pump', closed_loop_poles=None, gains=None))
    if tuned is not None:
        if tuned.system != base.system or tuned.limits != base.limits:
            raise ConfigError('the tuned params file has other physics or tension limits '
                              'than the compared one')
        out['tuned'] = tuned
    return {law: out[law] for law in LAW_ORDER if law in out}


@dataclass(frozen=True)
class Run:
    """One law's run in the comparison."""

    name: str
    a1: float  # out-of-plane libration frequency [rad/s]: the scale of A
    trajectory: Trajectory
    row: dict  # the table row (JSON-ready)


def run_one(name: str, law: TensionLaw, plant: PlantConfig, steps: int,
            progress: Optional[Progress] = None) -> Run:
    traj = simulate(plant, law, steps, progress)
    summary = summarize(traj, law)
    orbits = traj.stamps_ns / NS_PER_S / plant.system.orbit_period
    amp = amplitude(traj.states, law.a1)
    predicts = predicts_decay(law)  # pump: None, as the optimum (it predicts no decay)
    row = {'law': name,
           'predicted_decay_per_orbit': law.predicted_decay_per_orbit if predicts else None,
           'orbits_to_1_deg': orbits_to(amp, orbits, math.radians(TARGET_DEG)),
           'orbits_to_target': orbits_to_terminal(traj, plant, law.a1, TARGET),
           'clamped_fraction': summary['clamped_fraction'],
           'fitted_over_predicted': (fitted_over_predicted(traj.stamps_ns, traj.states, law)
                                     if predicts else None),
           **run_figures(traj, plant, law.a1)}
    return Run(name, law.a1, traj, row)


def run_figures(traj: Trajectory, plant: PlantConfig, a1: float) -> dict:
    """The row's figures of any run: amplitudes, tension range, worst theta~ and l - l*."""
    amp = np.degrees(amplitude(traj.states, a1))
    return {'initial_amplitude_deg': float(amp[0]), 'final_amplitude_deg': float(amp[-1]),
            'tension_min_N': float(np.min(-traj.applied)),
            'tension_max_N': float(np.max(-traj.applied)),
            'theta_max_deg': float(np.max(np.abs(theta_offset_deg(traj.states, plant)))),
            'length_max_percent': float(100.0 * np.max(np.abs(
                traj.states[:, LENGTH] / plant.system.nominal_length - 1.0)))}


def optimal_run(plant: PlantConfig, guesses: int,
                report: Optional[Callable[[str], None]] = None) -> Run:
    """The anchor: the time-optimal run to TARGET_DEG, as a row like the laws', with how
    many of its ``guesses`` converged (those that did not, or failed, are skipped: the
    optimum is the best of the others)."""
    result = time_optimal(plant, dataclasses.replace(TARGET, guesses=guesses), report)
    if not result.claim_met:
        raise SolverError(f'the time-optimal profile misses its claim: {result.claim_detail}')
    traj = result.trajectory
    row = {'law': OPTIMAL, 'predicted_decay_per_orbit': None,
           'orbits_to_1_deg': orbits_to(amplitude(traj.states, result.a1),
                                        traj.stamps_ns / NS_PER_S / plant.system.orbit_period,
                                        math.radians(TARGET_DEG)),
           'orbits_to_target': result.orbits_to_target,
           'clamped_fraction': 0.0,
           'fitted_over_predicted': None, **run_figures(traj, plant, result.a1),
           'guesses': len(result.spread),
           'guesses_converged': sum(g.feasible for g in result.spread)}
    return Run(OPTIMAL, result.a1, traj, row)


def with_ratios(runs: list[Run]) -> list[Run]:
    """Each row with ``ratio_to_optimal``: its orbits to the optimum's terminal condition
    (``orbits_to_target``) over the optimum's (None without an optimal run or when the
    row does not reach it)."""
    best = next((r.row['orbits_to_target'] for r in runs if r.name == OPTIMAL), None)
    for run in runs:
        reached = run.row['orbits_to_target']
        run.row['ratio_to_optimal'] = None if best is None or reached is None \
            else reached / best
    return runs


def compare(plant: PlantConfig, configs: dict[str, ControllerConfig], orbits: float,
            progress_for: Callable[[str], Optional[Progress]] = lambda name: None
            ) -> list[Run]:
    steps = steps_for_orbits(plant, orbits)
    return [run_one(name, derive(config), plant, steps, progress_for(name))
            for name, config in configs.items()]


def table_lines(runs: list[Run]) -> list[str]:
    """The comparison as a fixed-width text table."""
    head = (f'{"law":<16} {"decay pred.":>11} {"orbits to 1 deg":>15} {"to target":>11} '
            f'{"x optimal":>9} {"final A":>8} {"tension [N]":>15} {"clamped":>7} '
            f'{"max |theta~|":>12} {"max |l~|":>8}')
    lines = [head, '-' * len(head)]
    for run in runs:
        r = run.row
        reached, target = ('not reached' if r[k] is None else f'{r[k]:.2f}'
                           for k in ('orbits_to_1_deg', 'orbits_to_target'))
        decay = '-' if r['predicted_decay_per_orbit'] is None \
            else f'{r["predicted_decay_per_orbit"]:.4g}'
        ratio = '-' if r.get('ratio_to_optimal') is None else f'{r["ratio_to_optimal"]:.2f}'
        lines.append(f'{r["law"]:<16} {decay:>11} {reached:>15} {target:>11} {ratio:>9} '
                     f'{r["final_amplitude_deg"]:>7.3f}° '
                     f'{r["tension_min_N"]:>6.1f} - {r["tension_max_N"]:<6.1f} '
                     f'{100.0 * r["clamped_fraction"]:>6.2f}% {r["theta_max_deg"]:>11.2f}° '
                     f'{r["length_max_percent"]:>6.2f} %')
    return lines
