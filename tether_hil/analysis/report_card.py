"""A controller's report card from any bag (``tether-hil bag report``): how it answered,
how fast, how often the plant fell back on the fail-safe, how hard it pushed the band, and
how soon it brought the libration down, against the time-optimal bound when one is given.

Definitions (step k runs from state k to state k + 1; the last state starts no step):

* on time: a command answering state k that the plant requested over step k (lockstep:
  the step's requested tension is it; realtime: ``tether/state_true`` names it); late: a
  recorded answer to state k that the plant did not use over step k (it came after the
  step began, or after the lockstep fail-safe stepped); missing: the steps (control periods
  at a ``plant_rate``) no recorded command answers;
* refused: what the plant's last ``/diagnostics`` status counts (foreign, bad, stale,
  duplicate), and the recorded commands not sealed with the run's token;
* round trip: a command's send time minus the send time of the state it answers (the
  bag's publish times, wall clock);
* fail-safe steps: lockstep, steps taken without their state's answer; realtime, steps
  under no command once a command has come;
* saturation: steps whose applied tension is at a band limit;
* orbits to 1 deg (:func:`tether_hil.offline.metrics.orbits_to`) and to the station-keeping
  box (:func:`tether_hil.analysis.optimal.orbits_to_terminal`, the optimum's terminal
  condition), and their ratio to ``--optimal`` orbits.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

from tether_hil.analysis.optimal import orbits_to_terminal
from tether_hil.analysis.replay.record import configs, run_from_bag, trajectory
from tether_hil.offline.metrics import amplitude, measured_in, orbits_to
from tether_rig.errors import ConfigError
from tether_rig.names import NO_COMMAND, PLANT_NODE

REFUSED = {  # plant status key: why the plant refused such a command
    'foreign_commands': 'not sealed by the paired controller (no or another seal or token, '
                        'or a second controller instance)',
    'bad_commands': 'malformed (joint names, effort count) or a non-finite tension',
    'stale_commands': 'for a state the plant had already left (or before the first state)',
    'duplicate_commands': 'the last accepted command\'s stamp again',
}
TARGET_DEG = 1.0  # orbits to A <= 1 deg
NS_PER_MS = 1e6


@dataclass(frozen=True)
class ReportCard:
    """A controller's report card (see the module docstring for each figure)."""

    bag: str
    controller: str  # rig or external
    law: Optional[str]  # the law it declares (recorded tether_controller parameters), or None
    mode: str
    command_seal: str
    states: int
    orbits: float
    on_time: int
    late: int
    missing: int
    refused: dict[str, int]
    refused_why: dict[str, str]  # for each nonzero count
    rtt_ms: Optional[dict[str, float]]  # p50, p99, max; None: no send times recorded
    fail_safe_steps: Optional[int]  # None: the bag cannot tell (realtime without the stamps)
    saturated_steps: int
    saturated_fraction: float
    commands_outside_band: int
    initial_amplitude_deg: float
    final_amplitude_deg: float
    orbits_to_1deg: Optional[float]  # None: the run ends above 1 deg
    orbits_to_box: Optional[float]  # None: it ends outside the station-keeping box
    optimal_orbits: Optional[float]  # the bound given (--optimal)
    ratio_to_optimal: Optional[float]  # orbits_to_box / optimal_orbits

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def answers(run, plant) -> tuple[int, int, int]:
    """(on time, late, missing) of the commands answering the states that start a step."""
    steps = run.states.shape[0] - 1
    index = {int(s): k for k, s in enumerate(run.state_stamps_ns[:-1])}
    on_time = late = 0
    for stamp, tension in zip(run.command_stamps_ns.tolist(), run.commands.tolist()):
        k = index.get(stamp)
        if k is None:
            continue  # the last state's answer, or one for no recorded state
        if run.applied_stamps is not None:
            used = int(run.applied_stamps[k + 1]) == stamp
        else:
            used = run.requested is not None and float(run.requested[k + 1]) == tension
        on_time += used
        late += not used
    periods = steps if not plant.plant_rate else round(
        steps * plant.physics_period / plant.control_period)
    return on_time, late, max(0, periods - on_time - late)


def fail_safe_steps(run, on_time: int) -> Optional[int]:
    steps = run.states.shape[0] - 1
    if run.applied_stamps is None:
        return steps - on_time if run.requested is not None else None
    named = run.applied_stamps[1:]
    commanded = np.flatnonzero(named >= 0)
    if not commanded.size:
        return 0
    return int(np.count_nonzero(named[commanded[0]:] == NO_COMMAND))


def round_trip_ms(run) -> Optional[dict[str, float]]:
    sent = dict(zip(run.state_stamps_ns.tolist(), run.state_publish_ns.tolist()))
    if run.command_publish_ns is None:
        return None
    trips = [(c - sent[s]) / NS_PER_MS for s, c in zip(run.command_stamps_ns.tolist(),
                                                       run.command_publish_ns.tolist())
             if s in sent and c > 0 and sent[s] > 0]
    if not trips:
        return None
    return {'p50': float(np.percentile(trips, 50)), 'p99': float(np.percentile(trips, 99)),
            'max': float(np.max(trips)), 'count': len(trips)}


def report_card(directory: str | Path, optimal_orbits: Optional[float] = None) -> ReportCard:
    """The report card of the bag at ``directory`` (see :class:`ReportCard`);
    ``optimal_orbits``: the time-optimal bound [orbits] of the bag's case, > 0."""
    from tether_hil.bag import read_bag

    if optimal_orbits is not None and not (math.isfinite(optimal_orbits)
                                           and optimal_orbits > 0.0):
        raise ConfigError(f'--optimal {optimal_orbits!r}: must be a finite number of orbits '
                          '> 0 (the bound of tether-hil optimal for this case)')
    recorded = read_bag(directory)
    run = run_from_bag(recorded)
    if run.states.shape[0] < 2:
        raise ConfigError(f'{directory}: the bag holds fewer than two states: nothing to report')
    plant, law = configs(run)
    traj = trajectory(run, law)
    status = run.statuses.get(PLANT_NODE, {})
    refused = {key: int(status.get(key, 0)) for key in REFUSED}
    refused['foreign_commands'] = max(refused['foreign_commands'], run.foreign_commands)
    on_time, late, missing = answers(run, plant)
    lim = plant.limits
    pulls = -run.applied[1:]
    saturated = int(np.count_nonzero(np.isclose(pulls, lim.tension_min, rtol=0, atol=1e-9)
                                     | np.isclose(pulls, lim.tension_max, rtol=0, atol=1e-9)))
    outside = int(np.count_nonzero((-run.commands < lim.tension_min)
                                   | (-run.commands > lim.tension_max)))
    system, a1 = measured_in(traj, law)  # the plant's truth about the law's station
    amp = amplitude(traj.states, a1)
    orbits = traj.stamps_ns / 1e9 / system.orbit_period
    to_box = orbits_to_terminal(traj, system, a1)
    return ReportCard(
        bag=str(directory), controller='external' if run.external else 'rig',
        law=law.config.law if run.law_declared else None, mode=plant.mode,
        command_seal=plant.command_seal, states=int(run.states.shape[0]),
        orbits=float(orbits[-1]), on_time=on_time, late=late, missing=missing,
        refused=refused, refused_why={k: REFUSED[k] for k, n in refused.items() if n},
        rtt_ms=round_trip_ms(run), fail_safe_steps=fail_safe_steps(run, on_time),
        saturated_steps=saturated, saturated_fraction=saturated / pulls.size,
        commands_outside_band=outside, initial_amplitude_deg=math.degrees(amp[0]),
        final_amplitude_deg=math.degrees(amp[-1]),
        orbits_to_1deg=orbits_to(amp, orbits, math.radians(TARGET_DEG)),
        orbits_to_box=to_box, optimal_orbits=optimal_orbits,
        ratio_to_optimal=None if to_box is None or optimal_orbits is None
        else to_box / optimal_orbits)
