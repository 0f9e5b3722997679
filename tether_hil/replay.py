"""Replay checks on a recorded run: recompute what the nodes did and compare.

A run is read from a bag into plain arrays (:class:`RunRecord`) through
:mod:`tether_sim.messages`, the one message-conversion module, and checked with the pure
core:

* controller replay: each recorded command equals ``law.command(state)`` for the state it
  answers, bit for bit (the same code on the same float64 values);
* plant replay: each step re-integrated from the recorded state and applied tension lands
  on the next recorded state within ``PLANT_TOLERANCE`` of each state's scale;
* continuity: state stamps advance by exactly one control period, no command answers an
  unrecorded state, no state is answered twice;
* physics: the applied tension stays in its band; for the centre-manifold law the fitted
  decay of 1/A^2 agrees with the prediction within ``DECAY_RTOL``, and for the scheduled
  law the amplitude runs down at the pace its averaged reduced dynamics predicts
  (:func:`tether_hil.simulate.amplitude_clock`: fitted slope of the clock within
  ``DECAY_RTOL`` of 1); linear and rupp have no prediction to hold.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

from tether_controller.law import TensionLaw, derive
from tether_controller.params import CONTROLLER_PARAMS, MANIFOLD_LAWS, ControllerConfig
from tether_hil.simulate import Trajectory, fitted_decay_per_orbit, fitted_over_predicted
from tether_sim.integrator import ZohIntegrator
from tether_sim.params import (CONTROLLER_NODE, PLANT_NODE, PLANT_PARAMS, SHARED_PARAMS,
                               PlantConfig, recorded_values)

PLANT_TOLERANCE = 1e-9  # of each state's scale (1, Omega, 1, Omega, l*, l* Omega)
DECAY_RTOL = 0.10  # fitted vs predicted slope of 1/A^2
MIN_DECAY_ORBITS = 2.0  # shorter runs are too short to fit a slope


@dataclass(frozen=True)
class RunRecord:
    """What a bag says happened, as arrays."""

    parameters: Mapping[str, Mapping[str, Any]]  # node name -> recorded parameter values
    state_stamps_ns: np.ndarray  # (N,)
    states: np.ndarray  # (N, 6)
    applied: np.ndarray  # (N,) T the plant held over the step that ended at each state [N]
    command_stamps_ns: np.ndarray  # (M,) stamp of the state each command answers
    commands: np.ndarray  # (M,) T [N]
    resent_states: int = 0  # identical re-sends of an unanswered state, dropped
    repeated_commands: int = 0  # identical answers to those re-sends, dropped


@dataclass(frozen=True)
class Finding:
    check: str
    ok: bool
    detail: str

    def line(self) -> str:
        return f'{"PASS" if self.ok else "FAIL"} {self.check}: {self.detail}'


def configs(run: RunRecord) -> tuple[PlantConfig, TensionLaw]:
    for node in (PLANT_NODE, CONTROLLER_NODE):
        if node not in run.parameters:
            raise ValueError(f'the bag records no parameters of {node}')
    plant = PlantConfig.from_values(
        recorded_values(run.parameters[PLANT_NODE], SHARED_PARAMS + PLANT_PARAMS))
    controller = ControllerConfig.from_values(
        recorded_values(run.parameters[CONTROLLER_NODE], SHARED_PARAMS + CONTROLLER_PARAMS))
    if controller.system != plant.system:
        raise ValueError('the plant and the controller recorded different physics')
    return plant, derive(controller)


def run_from_messages(parameters: Mapping[str, Mapping[str, Any]],
                      messages: Iterable[tuple[str, bytes]]) -> RunRecord:
    """Build a :class:`RunRecord` from (topic, CDR bytes) pairs in recorded order.

    Topic names may be relative or fully qualified. A state re-sent by the lockstep plant
    (same stamp, same values: nobody had answered it yet) is one state, counted in
    ``resent_states``, and the controller's identical answer to the copy is one command,
    counted in ``repeated_commands``; the same stamp with other values stays in, for the
    continuity checks to flag.
    """
    from tether_sim import messages as msgs

    state_topic, command_topic = msgs.STATE_TOPIC.lstrip('/'), msgs.COMMAND_TOPIC.lstrip('/')
    # (bags name topics fully qualified: /tether/state)
    stamps, states, applied, cstamps, commands = [], [], [], [], []
    resent = repeated = 0
    answered: dict[int, float] = {}
    for topic, data in messages:
        name = topic.lstrip('/')
        if name == state_topic:
            stamp, state, tension = msgs.msg_to_state(msgs.deserialize(data, topic))
            if stamps and stamps[-1] == stamp and states[-1] == state \
                    and applied[-1] == tension:
                resent += 1
                continue
            stamps.append(stamp)
            states.append(state)
            applied.append(tension)
        elif name == command_topic:
            stamp, tension = msgs.msg_to_command(msgs.deserialize(data, topic))
            if answered.get(stamp) == tension:
                repeated += 1
                continue
            answered[stamp] = tension
            cstamps.append(stamp)
            commands.append(tension)
    return RunRecord(parameters, np.array(stamps, dtype=np.int64),
                     np.array(states, dtype=float).reshape(-1, 6), np.array(applied),
                     np.array(cstamps, dtype=np.int64), np.array(commands), resent, repeated)


def load_run(directory) -> RunRecord:
    """Read a finalised bag (see :func:`tether_hil.bag.read_bag` for its errors)."""
    from tether_hil.bag import read_bag

    b = read_bag(directory)
    return run_from_messages(b.parameters, ((m.topic, m.data) for m in b.messages))


def trajectory(run: RunRecord, law: TensionLaw) -> Trajectory:
    """The recorded run as a :class:`Trajectory`, for :func:`summarize`.

    Step k goes from state k to state k + 1; its command is the one answering state k (NaN
    if none was recorded) and its applied tension the one state k + 1 reports.
    """
    by_stamp = dict(zip(run.command_stamps_ns.tolist(), run.commands.tolist()))
    commanded = np.array([by_stamp.get(int(s), math.nan) for s in run.state_stamps_ns[:-1]])
    clamped = np.array([law.command(tuple(x))[1] for x in run.states[:-1]], dtype=bool)
    return Trajectory(run.state_stamps_ns - run.state_stamps_ns[0], run.states, commanded,
                      run.applied[1:], clamped)


def check_continuity(run: RunRecord, period_ns: int) -> list[Finding]:
    out = []
    steps = np.diff(run.state_stamps_ns)
    bad = np.flatnonzero(steps != period_ns)
    if run.states.shape[0] < 2:
        out.append(Finding('continuity', False, 'fewer than two states recorded'))
    elif bad.size:
        k = int(bad[0])
        kind = ('duplicated' if steps[k] == 0 else 'out of order' if steps[k] < 0
                else 'missing')
        out.append(Finding('continuity', False,
                           f'{bad.size} gap(s) in the state stamps; first at state {k}: '
                           f'{int(run.state_stamps_ns[k])} ns -> '
                           f'{int(run.state_stamps_ns[k + 1])} ns ({kind})'))
    else:
        out.append(Finding('continuity', True,
                           f'{run.states.shape[0]} states, one every {period_ns} ns'))
    known = set(run.state_stamps_ns.tolist())
    orphans = [s for s in run.command_stamps_ns.tolist() if s not in known]
    unique, counts = np.unique(run.command_stamps_ns, return_counts=True)
    twice = unique[counts > 1]
    if orphans or twice.size:
        out.append(Finding('commands', False,
                           f'{len(orphans)} command(s) answer no recorded state'
                           + (f' (first stamp {orphans[0]} ns)' if orphans else '')
                           + f'; {twice.size} state(s) answered more than once'))
    else:
        out.append(Finding('commands', True,
                           f'{run.commands.size} commands, each answering one recorded state'))
    return out


def check_controller(run: RunRecord, law: TensionLaw) -> Finding:
    index = {int(s): k for k, s in enumerate(run.state_stamps_ns)}
    mismatches = []
    for stamp, tension in zip(run.command_stamps_ns.tolist(), run.commands.tolist()):
        k = index.get(stamp)
        if k is None:
            continue
        state = tuple(run.states[k])
        expected = (law.command(state)[0] if all(map(math.isfinite, state))
                    else law.nominal_tension())
        if expected != tension:
            mismatches.append((stamp, tension, expected))
    if mismatches:
        stamp, got, want = mismatches[0]
        return Finding('controller replay', False,
                       f'{len(mismatches)} of {run.commands.size} commands differ from the '
                       f'law; first at {stamp} ns: recorded {got!r} N, law gives {want!r} N')
    return Finding('controller replay', True,
                   f'{run.commands.size} commands recomputed bit for bit')


def check_plant(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    sys_ = plant.system
    integ = ZohIntegrator(sys_, period_ns / 1e9)
    scale = np.array([1.0, sys_.orbit_rate, 1.0, sys_.orbit_rate, sys_.nominal_length,
                      sys_.nominal_length * sys_.orbit_rate])
    worst, where, checked = 0.0, None, 0
    for k in range(run.states.shape[0] - 1):
        if run.state_stamps_ns[k + 1] - run.state_stamps_ns[k] != period_ns:
            continue
        predicted = np.array(integ.step(tuple(run.states[k]), float(run.applied[k + 1])))
        err = float(np.max(np.abs(predicted - run.states[k + 1]) / scale))
        checked += 1
        if err > worst:
            worst, where = err, k
    if checked == 0:
        return Finding('plant replay', False, 'no consecutive states to re-integrate')
    if worst > PLANT_TOLERANCE:
        return Finding('plant replay', False,
                       f'step {where} -> {where + 1} lands {worst:.3g} (of the state scale) '
                       f'from the recorded state; tolerance {PLANT_TOLERANCE:g}')
    return Finding('plant replay', True,
                   f'{checked} steps re-integrated, worst deviation {worst:.3g} of scale')


def check_physics(run: RunRecord, plant: PlantConfig, law: TensionLaw) -> list[Finding]:
    lim = plant.limits
    applied = -run.applied[1:]  # the first state has no step behind it
    out = []
    if applied.size and (applied.min() < lim.tension_min or applied.max() > lim.tension_max):
        out.append(Finding('tension limits', False,
                           f'applied tension {applied.min():.6g}..{applied.max():.6g} N '
                           f'leaves [{lim.tension_min:g}, {lim.tension_max:g}] N'))
    else:
        out.append(Finding('tension limits', True,
                           f'{applied.min():.4g}..{applied.max():.4g} N within '
                           f'[{lim.tension_min:g}, {lim.tension_max:g}] N'))
    orbits = (run.state_stamps_ns[-1] - run.state_stamps_ns[0]) / 1e9 / plant.system.orbit_period
    if law.config.law not in MANIFOLD_LAWS:
        out.append(Finding('decay', True, f'not checked for the {law.config.law} law: a '
                           'baseline, whose slow decay (predicted '
                           f'{law.predicted_decay_per_orbit:.3g} rad^-2/orbit) the check does '
                           'not hold it to'))
    elif orbits < MIN_DECAY_ORBITS:
        out.append(Finding('decay', True, f'not checked: {orbits:.2f} orbits recorded, '
                           f'fewer than {MIN_DECAY_ORBITS:g}'))
    elif law.schedule is None:
        fitted = fitted_decay_per_orbit(run.state_stamps_ns - run.state_stamps_ns[0],
                                        run.states, law.a1, plant.system.orbit_period)
        predicted = law.predicted_decay_per_orbit
        ok = abs(fitted - predicted) <= DECAY_RTOL * abs(predicted)
        out.append(Finding('decay', ok, f'fitted {fitted:.4g} vs predicted {predicted:.4g} '
                           f'rad^-2/orbit (tolerance {DECAY_RTOL:.0%})'))
    else:
        ratio = fitted_over_predicted(run.state_stamps_ns - run.state_stamps_ns[0],
                                      run.states, law)
        if ratio is None:
            out.append(Finding('decay', True, 'not checked: the schedule predicts no decay '
                               '(lambda >= 0 at n_bar = 0) over part of the recorded '
                               'amplitudes'))
        else:
            out.append(Finding('decay', abs(ratio - 1.0) <= DECAY_RTOL,
                               f'amplitude clock runs at {ratio:.4f} x the scheduled '
                               f'prediction (tolerance {DECAY_RTOL:.0%})'))
    return out


def check_run(run: RunRecord) -> list[Finding]:
    """All replay checks; ValueError if the bag lacks what they need."""
    plant, law = configs(run)
    period_ns = round(plant.control_period * 1e9)
    return (check_continuity(run, period_ns) + [check_controller(run, law),
                                                check_plant(run, plant, period_ns)]
            + check_physics(run, plant, law))
