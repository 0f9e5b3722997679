"""Offline closed loop: the plant core and the law, stepped exactly as the nodes step them.

The controller sees the measured state (:attr:`Plant.measured`: the sensor faults applied)
and answers with :func:`tether_controller.safe.safe_command` (law mpc: its planner,
:mod:`tether_controller.law.mpc`); the plant's command path
applies the command faults. The HIL run sends the same float64 values over DDS, so a
lockstep run reproduces this trajectory bit for bit, faults included (tested in
``test/ros``).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional, Sequence

import numpy as np

from tether_controller.law import TensionLaw
from tether_controller.law.mpc import answerer
from tether_controller.safe import Command
from tether_hil.offline.metrics import amplitude
from tether_hil.offline.trajectory import Progress, Trajectory
from tether_rig.errors import ConfigError, SolverError
from tether_sim.model import STATE_NAMES, model_error
from tether_sim.params import PlantConfig
from tether_sim.plant import Plant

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
             progress: Optional[Progress] = None,
             answer: Optional[Callable[[int, Sequence[float]], Command]] = None) -> Trajectory:
    """Run ``steps`` control periods of plant + law; RuntimeError if the plant fails.

    ``answer(stamp_ns, measured state)``: the controller (default
    :func:`tether_controller.law.mpc.answerer` of ``law``; law mpc's planner has memory, so
    pass one to read its figures afterwards). The plant integrates its own physics
    (``config.system``, the truth) and the law commands on its model (``law.system``):
    where they differ, a model error, the trajectory's ``truth`` names the plant's."""
    model_error(config.system, law.system)  # refuses only a split equilibrium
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
    answer = answerer(law) if answer is None else answer
    for k in range(steps):
        tension, clamped[k], _ = answer(k * plant.period_ns, plant.measured)
        report = plant.step(tension)
        commanded[k], applied[k] = tension, report.applied_tension
        states[k + 1], measured[k + 1] = plant.state, plant.measured
        if progress is not None and k % report_every == 0:
            progress(k, steps)
    if progress is not None:
        progress(steps, steps)
    stamps = np.arange(steps + 1, dtype=np.int64) * plant.period_ns
    return Trajectory(stamps, states, commanded, applied, clamped, measured,
                      None if config.system == law.system else config.system)


PROBE_ORBITS = 1.0  # of closed loop run by domain_warnings: a libration and more


def domain_warnings(config: PlantConfig, law: TensionLaw) -> list[str]:
    """Why the initial state lies outside the region the law was derived for (empty: inside).

    The derivation assumes an unsaturated tension near the equilibrium, so two signs that
    the run will not show the law's predicted behaviour: the first command is clamped to
    the band, or the closed loop saturates during its first ``PROBE_ORBITS`` (the whole
    loop is run: the in-plane feedback answers the quadratic term m u~, so an open-loop
    bound on the swing of u~ alone overstates the tension by far). Law pump saturates the
    band by design (bang-bang) and predicts no decay rate: only a failing loop is said.
    Law mpc is not probed (its first plan is the search of ``tether-hil optimal``; where no
    horizon reaches the target, the linear law holds the station).
    """
    if law.config.law == 'mpc':
        return []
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
    except SolverError as err:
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
