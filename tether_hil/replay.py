"""Replay checks on a recorded run: recompute what the nodes did and compare.

A run is read from a bag into plain arrays (:class:`RunRecord`) through
:mod:`tether_rig.messages`, the one message-conversion module, and checked with the pure
core:

* controller replay: each recorded command equals
  :func:`tether_controller.safe.safe_command` of the measured state (``tether/state``) it
  answers, bit for bit (the same code on the same float64 values);
* plant replay: each step re-integrated from the recorded true state
  (``tether/state_true``; bags without it: the measured state) and applied tension lands
  on the next true state within ``PLANT_TOLERANCE`` of each state's scale;
* sensor replay: the measured states equal the sensor model of :mod:`tether_sim.faults`
  applied to the true states with the recorded seed, bit for bit (no sensor faults: equal);
* command-path replay: the applied tensions equal the command path (drops, delay,
  scheduled faults, actuator, band) run on the recorded requested tensions, bit for bit;
* continuity: state stamps advance by exactly one control period, no command answers an
  unrecorded state, no state is answered twice;
* command integrity: every recorded command is sealed by the run's controller
  (:mod:`tether_rig.pairing`, the recorded ``pairing_token``); the others are counted as
  foreign and kept out of the checks above, and each tension the plant requested
  (``tether/state_true``) is explained by a sealed command answering that state (realtime:
  one held, stamped at most ``command_timeout`` earlier) or is the fail-safe nominal tension;
* physics: the applied tension stays in its band; without injected faults (with faults
  the decay is what is being measured, not a rig check), for the centre-manifold law the
  fitted decay of 1/A^2 agrees with the prediction within ``DECAY_RTOL``, and for the
  scheduled law the amplitude runs down at the pace its averaged reduced dynamics predicts
  (:func:`tether_hil.simulate.amplitude_clock`: fitted slope of the clock within
  ``DECAY_RTOL`` of 1); linear and rupp have no prediction to hold.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Optional

import numpy as np

from tether_controller.law import TensionLaw, derive
from tether_controller.params import CONTROLLER_PARAMS, MANIFOLD_LAWS, ControllerConfig
from tether_controller.safe import safe_command
from tether_rig import pairing
from tether_hil.simulate import Trajectory, fitted_decay_per_orbit, fitted_over_predicted
from tether_sim.faults import FaultInjector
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
    true_states: Optional[np.ndarray] = None  # (N, 6) tether/state_true; None: not recorded
    requested: Optional[np.ndarray] = None  # (N,) T that entered the command path [N]
    sealed: bool = False  # the bag records a pairing_token: commands are sealed
    foreign_commands: int = 0  # recorded commands not sealed by the run's controller
    first_foreign: str = ''  # what the first of them was

    @property
    def truth(self) -> np.ndarray:
        """The true states, or the measured ones for a bag without tether/state_true."""
        return self.states if self.true_states is None else self.true_states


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
    from tether_rig import messages as msgs

    state_topic, command_topic = msgs.STATE_TOPIC.lstrip('/'), msgs.COMMAND_TOPIC.lstrip('/')
    true_topic = msgs.STATE_TRUE_TOPIC.lstrip('/')
    # (bags name topics fully qualified: /tether/state)
    stamps, states, applied, cstamps, commands = [], [], [], [], []
    truth: dict[int, tuple[tuple, float]] = {}  # stamp -> (true state, requested T)
    resent = repeated = foreign = 0
    first_foreign = ''
    answered: dict[int, float] = {}
    token = parameters.get(PLANT_NODE, {}).get('pairing_token')  # None: before pairing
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
        elif name == true_topic:
            msg = msgs.deserialize(data, topic)
            stamp, state, _ = msgs.msg_to_state(msg)
            truth.setdefault(stamp, (state, msgs.requested_tension(msg)))
        elif name == command_topic:
            msg = msgs.deserialize(data, topic)
            if token is not None and not sealed_command(token, msg):
                foreign += 1
                if not first_foreign:
                    first_foreign = _describe_command(msg)
                continue
            stamp, tension = msgs.msg_to_command(msg)
            if answered.get(stamp) == tension:
                repeated += 1
                continue
            answered[stamp] = tension
            cstamps.append(stamp)
            commands.append(tension)
    true_states = requested = None
    if truth:
        missing = ((math.nan,) * 6, math.nan)  # a state without its true state
        true_states = np.array([truth.get(s, missing)[0] for s in stamps]).reshape(-1, 6)
        requested = np.array([truth.get(s, missing)[1] for s in stamps])
    return RunRecord(parameters, np.array(stamps, dtype=np.int64),
                     np.array(states, dtype=float).reshape(-1, 6), np.array(applied),
                     np.array(cstamps, dtype=np.int64), np.array(commands), resent, repeated,
                     true_states, requested, token is not None, foreign, first_foreign)


def sealed_command(token: str, msg) -> bool:
    """Whether a recorded command message is laid out as one and sealed with ``token``."""
    from tether_rig import messages as msgs

    try:
        stamp, tension, seal = msgs.command_fields(msg)
    except ValueError:
        return False
    return pairing.sealed_by(token, seal, stamp, tension) is not None


def _describe_command(msg) -> str:
    from tether_rig import messages as msgs

    stamp = msgs.stamp_to_ns(msg.header.stamp)
    return (f'T = {list(msg.effort)!r} N for {stamp} ns, frame_id '
            f'{msg.header.frame_id[:40]!r}')


def load_run(directory) -> RunRecord:
    """Read a finalised bag (see :func:`tether_hil.bag.read_bag` for its errors)."""
    from tether_hil.bag import read_bag

    b = read_bag(directory)
    return run_from_messages(b.parameters, ((m.topic, m.data) for m in b.messages))


def trajectory(run: RunRecord, law: TensionLaw) -> Trajectory:
    """The recorded run as a :class:`Trajectory`, for :func:`summarize`.

    Step k goes from state k to state k + 1; its command is the one answering state k (NaN
    if none was recorded) and its applied tension the one state k + 1 reports. States are
    the true ones, ``measured`` what the controller saw.
    """
    by_stamp = dict(zip(run.command_stamps_ns.tolist(), run.commands.tolist()))
    commanded = np.array([by_stamp.get(int(s), math.nan) for s in run.state_stamps_ns[:-1]])
    clamped = np.array([safe_command(law, tuple(x)).clamped for x in run.states[:-1]],
                       dtype=bool)
    return Trajectory(run.state_stamps_ns - run.state_stamps_ns[0], run.truth, commanded,
                      run.applied[1:], clamped, run.states)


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


def check_integrity(run: RunRecord, plant: PlantConfig, period_ns: int) -> list[Finding]:
    """No foreign command recorded; each requested tension explained (module docstring)."""
    if not run.sealed:
        out = [Finding('command integrity', True, 'not checked: the bag records no '
                       'pairing_token (recorded before commands were sealed); every recorded '
                       'command is taken as the controller\'s')]
    elif run.foreign_commands:
        out = [Finding('command integrity', False,
                       f'{run.foreign_commands} recorded command(s) not sealed by the run\'s '
                       f'controller (a foreign publisher on the command topic); first: '
                       f'{run.first_foreign}')]
    else:
        out = [Finding('command integrity', True, f'{run.commands.size} commands, all sealed '
                       'by the run\'s controller')]
    return out + [check_explained(run, plant, period_ns)]


def check_explained(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    """Each requested tension is a controller command for its state, or the fail-safe."""
    if run.requested is None:
        return Finding('tensions explained', not run.sealed,
                       'not checked: no tether/state_true recorded')
    nominal = -plant.system.nominal_tension_magnitude()
    window = 0 if plant.mode == 'lockstep' else round(plant.command_timeout * 1e9)
    by_stamp: dict[int, set[float]] = {}
    for stamp, tension in zip(run.command_stamps_ns.tolist(), run.commands.tolist()):
        by_stamp.setdefault(stamp, set()).add(tension)
    stamps = np.array(sorted(by_stamp), dtype=np.int64)
    unexplained, fail_safe = [], 0
    for k in range(run.states.shape[0] - 1):
        wanted = float(run.requested[k + 1])
        stamp = int(run.state_stamps_ns[k])
        lo = np.searchsorted(stamps, stamp - window, side='left')
        hi = np.searchsorted(stamps, stamp, side='right')
        if any(wanted in by_stamp[int(s)] for s in stamps[lo:hi]):
            continue
        if wanted == nominal:
            fail_safe += 1
            continue
        unexplained.append(k)
    if unexplained:
        k = unexplained[0]
        return Finding('tensions explained', False,
                       f'{len(unexplained)} requested tension(s) match no recorded command of '
                       f'the controller; first over step {k} (t = '
                       f'{int(run.state_stamps_ns[k]) / 1e9:g} s): requested '
                       f'{float(run.requested[k + 1])!r} N')
    return Finding('tensions explained', True,
                   f'{run.states.shape[0] - 1} requested tensions: each a controller command '
                   f'for its state or the fail-safe nominal tension ({fail_safe} fail-safe)')


def check_controller(run: RunRecord, law: TensionLaw) -> Finding:
    index = {int(s): k for k, s in enumerate(run.state_stamps_ns)}
    mismatches = []
    for stamp, tension in zip(run.command_stamps_ns.tolist(), run.commands.tolist()):
        k = index.get(stamp)
        if k is None:
            continue
        expected = safe_command(law, tuple(run.states[k])).tension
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
    states = run.truth
    if not np.isfinite(states).all():
        k = int(np.flatnonzero(~np.isfinite(states).all(axis=1))[0])
        return Finding('plant replay', False, f'state {k} ({int(run.state_stamps_ns[k])} ns) '
                       'has no recorded true state')
    for k in range(states.shape[0] - 1):
        if run.state_stamps_ns[k + 1] - run.state_stamps_ns[k] != period_ns:
            continue
        predicted = np.array(integ.step(tuple(states[k]), float(run.applied[k + 1])))
        err = float(np.max(np.abs(predicted - states[k + 1]) / scale))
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


def injector(plant: PlantConfig) -> FaultInjector:
    """A fresh command path and sensor model of ``plant``, as the plant started them."""
    period_ns = round(plant.control_period * 1e9)
    return FaultInjector(plant.faults, period_ns, -plant.system.nominal_tension_magnitude(),
                         plant.limits)


def check_sensor(run: RunRecord, plant: PlantConfig) -> Finding:
    if run.true_states is None:
        ok = not plant.faults.sensor_faults
        return Finding('sensor replay', ok, 'not checked: no tether/state_true recorded'
                       + ('' if ok else ', but sensor faults are configured'))
    model = injector(plant)
    bad = [k for k in range(run.states.shape[0])
           if model.measure(tuple(run.true_states[k])) != tuple(run.states[k])]
    what = 'sensor model (seed {})'.format(plant.faults.seed) if plant.faults.sensor_faults \
        else 'true state (no sensor faults)'
    if bad:
        return Finding('sensor replay', False, f'{len(bad)} of {run.states.shape[0]} measured '
                       f'states differ from the {what}; first at state {bad[0]}')
    return Finding('sensor replay', True, f'{run.states.shape[0]} measured states equal the '
                   f'{what} bit for bit')


def check_command_path(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    command_faults = plant.faults.command_faults
    if run.requested is None:
        return Finding('command-path replay', not command_faults,
                       'not checked: no tether/state_true recorded'
                       + (', but command faults are configured' if command_faults else ''))
    if np.any(np.diff(run.state_stamps_ns) != period_ns) or \
            run.state_stamps_ns.size and run.state_stamps_ns[0] != 0:
        return Finding('command-path replay', False, 'not checked: the states do not run '
                       'from t = 0 one period apart (see continuity)')
    path = injector(plant)
    bad = []
    for k in range(run.states.shape[0] - 1):
        applied, _, _ = path.command_path(float(run.requested[k + 1]),
                                          int(run.state_stamps_ns[k]))
        if applied != run.applied[k + 1]:
            bad.append(k)
    if bad:
        k = bad[0]
        return Finding('command-path replay', False,
                       f'{len(bad)} applied tension(s) differ from the command path; first '
                       f'over step {k}: recorded {run.applied[k + 1]!r} N')
    counts = ', '.join(f'{n} {e}' for e, n in path.counts.items() if n) or 'no fault events'
    return Finding('command-path replay', True, f'{run.states.shape[0] - 1} applied tensions '
                   f'recomputed bit for bit ({counts})')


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
    elif plant.faults.active():
        out.append(Finding('decay', True, 'not checked: faults injected ('
                           + '; '.join(plant.faults.active()) + ')'))
    elif orbits < MIN_DECAY_ORBITS:
        out.append(Finding('decay', True, f'not checked: {orbits:.2f} orbits recorded, '
                           f'fewer than {MIN_DECAY_ORBITS:g}'))
    elif law.schedule is None:
        fitted = fitted_decay_per_orbit(run.state_stamps_ns - run.state_stamps_ns[0],
                                        run.truth, law.a1, plant.system.orbit_period)
        predicted = law.predicted_decay_per_orbit
        ok = abs(fitted - predicted) <= DECAY_RTOL * abs(predicted)
        out.append(Finding('decay', ok, f'fitted {fitted:.4g} vs predicted {predicted:.4g} '
                           f'rad^-2/orbit (tolerance {DECAY_RTOL:.0%})'))
    else:
        ratio = fitted_over_predicted(run.state_stamps_ns - run.state_stamps_ns[0],
                                      run.truth, law)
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
    return (check_continuity(run, period_ns) + check_integrity(run, plant, period_ns)
            + [check_controller(run, law), check_plant(run, plant, period_ns),
               check_sensor(run, plant), check_command_path(run, plant, period_ns)]
            + check_physics(run, plant, law))
