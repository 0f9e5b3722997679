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
* continuity: state stamps advance by exactly one plant step (the control period, or
  ``1 / plant_rate``: a physics-rate run is re-integrated and replayed step by step), no
  command answers an unrecorded state (each command carries the stamp of the state it was
  computed from, also from a controller on its own clock), no state is answered twice;
* the run it describes: the planned length (``stop_after_steps``) against the recorded
  one, the law record against a re-derivation from the recorded parameters, the first
  state against equilibrium + ``initial_offset``, the mode (lockstep: every state but the
  last answered; realtime: states paced at ``control_period / time_scale`` of wall time),
  and the commands inside the band, clamped exactly where the law clamps;
* profile replay (a bag of ``tether-hil optimal``, whose commands are a stored profile, not
  a law): each command equals its period's tension of the bag's profile record, bit for
  bit, and the profile re-simulated by the plant from the initial state gives the recorded
  true states bit for bit (this replaces the controller replay; the law's clamping and
  decay checks do not apply);
* command integrity: every recorded command is sealed by the run's controller
  (:mod:`tether_rig.pairing`, the recorded ``pairing_token``); the others are counted as
  foreign and kept out of the checks above, and each tension the plant requested
  (``tether/state_true``) is explained by a sealed command answering that state (realtime:
  one held, stamped at most ``command_timeout`` earlier; a bag that records the applied
  command's stamp per step, ``header.frame_id`` of ``tether/state_true``, is held to exactly
  that command) or is the fail-safe nominal tension;
* physics: the applied tension stays in its band; without injected faults (with faults
  the decay is what is being measured, not a rig check), for the centre-manifold law the
  fitted decay of 1/A^2 agrees with the prediction within ``DECAY_RTOL``, and for the
  scheduled law the amplitude runs down at the pace its averaged reduced dynamics predicts
  (:func:`tether_hil.simulate.amplitude_clock`: fitted slope of the clock within
  ``DECAY_RTOL`` of 1); linear and rupp have no prediction to hold.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

import numpy as np

from tether_controller.law import TensionLaw, derive
from tether_controller.params import CONTROLLER_PARAMS, MANIFOLD_LAWS, ControllerConfig
from tether_controller.safe import safe_command
from tether_hil.bag.format import shorten
from tether_hil.simulate import (Trajectory, fitted_decay_per_orbit, fitted_over_predicted,
                                 steps_for_orbits)
from tether_rig import pairing
from tether_rig.errors import ConfigError, DamagedBagError, TetherHilError
from tether_rig.names import CONTROLLER_NODE, NO_COMMAND, PLANT_NODE, RECORDER_NODE
from tether_rig.params import SHARED_PARAMS, recorded_values
from tether_sim.faults import FaultInjector
from tether_sim.integrator import ZohIntegrator
from tether_sim.model import STATE_NAMES
from tether_sim.params import PLANT_PARAMS, PlantConfig
from tether_sim.plant import Plant

NOT_NAMED = -2  # applied_stamps: the state's tether/state_true names no command
PLANT_TOLERANCE = 1e-9  # of each state's scale (1, Omega, 1, Omega, l*, l* Omega)
DECAY_RTOL = 0.10  # fitted vs predicted slope of 1/A^2
MIN_DECAY_ORBITS = 2.0  # shorter runs are too short to fit a slope
PACING_RANGE = (0.5, 2.0)  # realtime: median wall spacing of the states / the planned one
Progress = Callable[[int, int], None]  # (done, total)
PhaseProgress = Callable[[str, str], Optional[Progress]]  # (label, unit) -> progress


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
    state_publish_ns: Optional[np.ndarray] = None  # (N,) wall send time of each state
    law_record: Optional[Mapping[str, Any]] = None  # the bag's law record, as recorded
    recovered: Optional[Mapping[str, str]] = None  # the mark of bag recover, if any
    profile: Optional[Mapping[str, Any]] = None  # the profile record (optimal), as recorded
    sealed: bool = False  # the bag records a pairing_token: commands are sealed
    foreign_commands: int = 0  # recorded commands not sealed by the run's controller
    first_foreign: str = ''  # what the first of them was
    # (N,) stamp of the command requested over the step to each state, NO_COMMAND (-1):
    # none, the nominal tension; NOT_NAMED (-2): that state names none. None: no state
    # names one (lockstep, or a bag from before plant_rate)
    applied_stamps: Optional[np.ndarray] = None

    @property
    def truth(self) -> np.ndarray:
        """The true states, or the measured ones for a bag without tether/state_true."""
        return self.states if self.true_states is None else self.true_states


@dataclass(frozen=True)
class Finding:
    """One check's outcome: PASS, FAIL, SKIP (not checked, acceptable) or WARN (passed,
    with something the user should know)."""

    check: str
    ok: bool
    detail: str
    skipped: bool = False
    warning: bool = False

    @property
    def status(self) -> str:
        if not self.ok:
            return 'FAIL'
        return 'SKIP' if self.skipped else 'WARN' if self.warning else 'PASS'

    def line(self) -> str:
        return f'{self.status} {self.check}: {self.detail}'

    def as_dict(self) -> dict[str, Any]:
        return {'check': self.check, 'status': self.status, 'ok': self.ok,
                'detail': self.detail}


def skip(check: str, detail: str) -> Finding:
    return Finding(check, True, f'not checked: {detail}', skipped=True)


def configs(run: RunRecord) -> tuple[PlantConfig, TensionLaw]:
    for node in (PLANT_NODE, CONTROLLER_NODE):
        if node not in run.parameters:
            raise ConfigError(f'the bag records no parameters of {node}')
    plant = PlantConfig.from_values(
        recorded_values(run.parameters[PLANT_NODE], SHARED_PARAMS + PLANT_PARAMS))
    controller = ControllerConfig.from_values(
        recorded_values(run.parameters[CONTROLLER_NODE], SHARED_PARAMS + CONTROLLER_PARAMS))
    if controller.system != plant.system:
        raise ConfigError('the plant and the controller recorded different physics')
    return plant, derive(controller)


def run_from_messages(parameters: Mapping[str, Mapping[str, Any]],
                      messages: Iterable[Sequence], where: str = 'the bag',
                      progress: Optional[Progress] = None, total: int = 0,
                      **extra: Any) -> RunRecord:
    """Build a :class:`RunRecord` from (topic, CDR bytes[, publish time ns]) in recorded
    order; ``extra``: the record's other fields (``law_record``, ``recovered``).

    A message that does not decode is a DamagedBagError naming ``where`` and the message.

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
    truth: dict[int, tuple[tuple, float, int]] = {}  # stamp -> (true state, requested T,
    # stamp of the requested command or NO_COMMAND, NOT_NAMED)
    resent = repeated = foreign = 0
    first_foreign = ''
    answered: dict[int, float] = {}
    token = parameters.get(PLANT_NODE, {}).get('pairing_token')  # None: before pairing
    published: list[int] = []
    for i, item in enumerate(messages):
        topic, data = item[0], item[1]
        name = topic.lstrip('/')
        if progress is not None and i % 10_000 == 0:
            progress(i, total)
        try:
            if name == state_topic:
                stamp, state, tension = msgs.msg_to_state(msgs.deserialize(data, topic))
            elif name == true_topic:
                msg = msgs.deserialize(data, topic)
                stamp, state, _ = msgs.msg_to_state(msg)
                requested_t = msgs.requested_tension(msg)
                applied_stamp = msgs.command_stamp(msg)
            elif name == command_topic:
                msg = msgs.deserialize(data, topic)
                sealed = token is None or sealed_command(token, msg)
                if sealed:
                    stamp, tension = msgs.msg_to_command(msg)
        except Exception as err:  # noqa: BLE001 (whatever the decoder says, the bag is bad)
            raise DamagedBagError(f'{where}: message {i} on {topic} is malformed or does not '
                                  f'decode: {type(err).__name__}: {shorten(str(err))}') from err
        if name == state_topic:
            if stamps and stamps[-1] == stamp and states[-1] == state \
                    and applied[-1] == tension:
                resent += 1
                continue
            stamps.append(stamp)
            states.append(state)
            applied.append(tension)
            published.append(item[2] if len(item) > 2 else -1)
        elif name == true_topic:
            truth.setdefault(stamp, (state, requested_t,
                                     NOT_NAMED if applied_stamp is None else applied_stamp))
        elif name == command_topic:
            if not sealed:
                foreign += 1
                if not first_foreign:
                    first_foreign = _describe_command(msg)
                continue
            if answered.get(stamp) == tension:
                repeated += 1
                continue
            answered[stamp] = tension
            cstamps.append(stamp)
            commands.append(tension)
    if progress is not None:
        progress(total, total)
    true_states = requested = applied_stamps = None
    if truth:
        missing = ((math.nan,) * 6, math.nan, NOT_NAMED)  # a state without its true state
        true_states = np.array([truth.get(s, missing)[0] for s in stamps]).reshape(-1, 6)
        requested = np.array([truth.get(s, missing)[1] for s in stamps])
        applied_stamps = np.array([truth.get(s, missing)[2] for s in stamps], dtype=np.int64)
        if (applied_stamps == NOT_NAMED).all():  # lockstep, or from before plant_rate
            applied_stamps = None
    return RunRecord(parameters, np.array(stamps, dtype=np.int64),
                     np.array(states, dtype=float).reshape(-1, 6), np.array(applied),
                     np.array(cstamps, dtype=np.int64), np.array(commands), resent, repeated,
                     true_states, requested, np.array(published, dtype=np.int64),
                     sealed=token is not None, foreign_commands=foreign,
                     first_foreign=first_foreign, applied_stamps=applied_stamps, **extra)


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


def run_from_bag(recorded, progress: Optional[Progress] = None) -> RunRecord:
    """The :class:`RunRecord` of a bag read by :func:`tether_hil.bag.read_bag`."""
    return run_from_messages(recorded.parameters,
                             ((m.topic, m.data, m.publish_time_ns) for m in recorded.messages),
                             str(recorded.directory), progress, len(recorded.messages),
                             law_record=recorded.law, recovered=recorded.recovered,
                             profile=recorded.profile)


def load_run(directory, progress: Optional[PhaseProgress] = None) -> RunRecord:
    """Read a finalised bag (see :func:`tether_hil.bag.read_bag` for its errors)."""
    from tether_hil.bag import read_bag

    def phase(label: str, unit: str) -> Optional[Progress]:
        return None if progress is None else progress(label, unit)

    return run_from_bag(read_bag(directory, phase('reading', 'messages')),
                        phase('decoding', 'messages'))


def trajectory(run: RunRecord, law: TensionLaw) -> Trajectory:
    """The recorded run as a :class:`Trajectory`, for :func:`summarize`.

    Step k goes from state k to state k + 1; its command is the one answering state k (NaN
    if none was recorded) and its applied tension the one state k + 1 reports. States are
    the true ones, ``measured`` what the controller saw.
    """
    by_stamp = dict(zip(run.command_stamps_ns.tolist(), run.commands.tolist()))
    commanded = np.array([by_stamp.get(int(s), math.nan) for s in run.state_stamps_ns[:-1]])
    clamped = np.array([run.profile is None and safe_command(law, tuple(x)).clamped
                        for x in run.states[:-1]], dtype=bool)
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
        out = [skip('command integrity', 'the bag records no pairing_token (recorded before '
                    'commands were sealed); every recorded command is taken as the '
                    'controller\'s')]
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
        if not run.sealed:
            return skip('tensions explained', 'no tether/state_true recorded')
        return Finding('tensions explained', False, 'not checked: no tether/state_true recorded')
    nominal = -plant.system.nominal_tension_magnitude()
    window = 0 if plant.mode == 'lockstep' else round(plant.command_timeout * 1e9)
    if run.applied_stamps is not None:
        return check_applied(run, nominal, window)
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


def check_applied(run: RunRecord, nominal: float, window_ns: int) -> Finding:
    """Each step's requested tension is the command the plant names for it (recorded,
    sealed, not ahead of the step, at most ``window_ns`` old), or none and the nominal
    tension (before the first command, or fail-safe)."""
    by_stamp = dict(zip(run.command_stamps_ns.tolist(), run.commands.tolist()))
    wrong: list[tuple[int, str]] = []
    held = fail_safe = 0
    for k in range(run.states.shape[0] - 1):
        wanted, source = float(run.requested[k + 1]), int(run.applied_stamps[k + 1])
        start = int(run.state_stamps_ns[k])
        if source == NOT_NAMED:
            wrong.append((k, 'the state names no applied command'))
        elif source == NO_COMMAND:
            fail_safe += 1
            if wanted != nominal:
                wrong.append((k, f'requested {wanted!r} N without a command'))
        elif source not in by_stamp:
            wrong.append((k, f'the applied command ({source} ns) is not recorded'))
        elif not start - window_ns <= source <= start:
            wrong.append((k, f'the applied command ({source} ns) is not held at {start} ns'))
        elif by_stamp[source] != wanted:
            wrong.append((k, f'requested {wanted!r} N, the applied command ({source} ns) '
                          f'says {by_stamp[source]!r} N'))
        else:
            held += 1
    if wrong:
        k, why = wrong[0]
        return Finding('tensions explained', False,
                       f'{len(wrong)} step(s) not explained by the command they name; first '
                       f'over step {k} (t = {int(run.state_stamps_ns[k]) / 1e9:g} s): {why}')
    used = len(set(run.applied_stamps[run.applied_stamps >= 0].tolist()))
    return Finding('tensions explained', True,
                   f'{run.states.shape[0] - 1} steps: {held} under the recorded command they '
                   f'name ({used} distinct commands), {fail_safe} under the nominal tension '
                   'without one')


def check_controller(run: RunRecord, law: TensionLaw) -> Finding:
    index = {int(s): k for k, s in enumerate(run.state_stamps_ns)}
    mismatches = []
    for stamp, tension in zip(run.command_stamps_ns.tolist(), run.commands.tolist()):
        k = index.get(stamp)
        if k is None:
            continue
        expected = safe_command(law, tuple(run.states[k])).tension
        if expected != tension:
            mismatches.append((stamp, tension, float(expected)))
    if mismatches:
        stamp, got, want = mismatches[0]
        return Finding('controller replay', False,
                       f'{len(mismatches)} of {run.commands.size} commands differ from the '
                       f'law; first at {stamp} ns: recorded {got!r} N, law gives {want!r} N')
    return Finding('controller replay', True,
                   f'{run.commands.size} commands recomputed bit for bit')


def check_profile(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    """The commands are the profile record's tensions, and the profile re-simulated by the
    plant is the recorded run, both bit for bit."""
    from tether_hil.optimal import resimulate

    tensions = run.profile.get('tensions_N')
    steps = run.states.shape[0] - 1
    if not isinstance(tensions, list) or len(tensions) != steps or not all(
            isinstance(t, float) and math.isfinite(t) for t in tensions):
        return Finding('profile replay', False, f'the profile record holds no {steps} finite '
                       'tensions (key tensions_N), one per recorded step')
    bad = [(s, t) for s, t in zip(run.command_stamps_ns.tolist(), run.commands.tolist())
           if s % period_ns or not 0 <= s // period_ns < steps
           or tensions[s // period_ns] != t]
    if bad:
        stamp, got = bad[0]
        return Finding('profile replay', False, f'{len(bad)} of {run.commands.size} commands '
                       f'differ from the stored profile; first at {stamp} ns: recorded {got!r} N')
    states = resimulate(plant, np.array(tensions)).states
    differ = np.flatnonzero(np.any(states != run.truth, axis=1))
    if differ.size:
        return Finding('profile replay', False, f'the profile re-simulated by the plant leaves '
                       f'the recorded run at state {int(differ[0])} ({differ.size} of '
                       f'{states.shape[0]} states differ)')
    return Finding('profile replay', True, f'{run.commands.size} commands are the stored '
                   f'profile ({run.profile.get("source", "?")}); its re-simulation is the '
                   'recorded run, bit for bit')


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
    return FaultInjector(plant.faults, plant.step_ns,
                         -plant.system.nominal_tension_magnitude(), plant.limits)


def check_sensor(run: RunRecord, plant: PlantConfig) -> Finding:
    if run.true_states is None:
        if not plant.faults.sensor_faults:
            return skip('sensor replay', 'no tether/state_true recorded')
        return Finding('sensor replay', False, 'not checked: no tether/state_true recorded, '
                       'but sensor faults are configured')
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
        if not command_faults:
            return skip('command-path replay', 'no tether/state_true recorded')
        return Finding('command-path replay', False, 'not checked: no tether/state_true '
                       'recorded, but command faults are configured')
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


def steps_recorded(run: RunRecord, plant: PlantConfig) -> int:
    """Plant steps between the first and the last recorded state."""
    return round((run.state_stamps_ns[-1] - run.state_stamps_ns[0]) / plant.step_ns)


def check_band(run: RunRecord, plant: PlantConfig, law: TensionLaw) -> Finding:
    """Applied tensions and commands inside the band; the commands at a band limit are
    exactly those the law clamps (``run`` has at least two states)."""
    lim = plant.limits
    band = f'[{lim.tension_min:g}, {lim.tension_max:g}] N'
    applied = -run.applied[1:]  # the first state has no step behind it
    if not np.isfinite(applied).all() or applied.min() < lim.tension_min \
            or applied.max() > lim.tension_max:
        return Finding('tension limits', False, f'applied tension {applied.min():.6g}..'
                       f'{applied.max():.6g} N leaves {band}')
    pulls = -run.commands
    outside = np.flatnonzero(~((pulls >= lim.tension_min) & (pulls <= lim.tension_max)))
    if outside.size:
        return Finding('tension limits', False, f'{outside.size} command(s) outside {band}; '
                       f'first {run.commands[outside[0]]!r} N')
    if run.profile is not None:
        return Finding('tension limits', True, f'{applied.min():.4g}..{applied.max():.4g} N '
                       f'within {band}; the commands are a stored profile (no law clamps)')
    index = {int(t): k for k, t in enumerate(run.state_stamps_ns)}
    clamped = sum(safe_command(law, tuple(run.states[index[int(t)]])).clamped
                  for t in run.command_stamps_ns if int(t) in index)
    at_limit = int(np.count_nonzero((pulls == lim.tension_min) | (pulls == lim.tension_max)))
    if at_limit != clamped:
        return Finding('tension limits', False, f'{at_limit} command(s) at a band limit, but '
                       f'the law clamps {clamped} of the recorded states')
    return Finding('tension limits', True, f'{applied.min():.4g}..{applied.max():.4g} N '
                   f'within {band}; {clamped} command(s) clamped, as the law clamps them')


def check_physics(run: RunRecord, plant: PlantConfig, law: TensionLaw) -> list[Finding]:
    out = [check_band(run, plant, law)]
    orbits = (run.state_stamps_ns[-1] - run.state_stamps_ns[0]) / 1e9 / plant.system.orbit_period
    if run.profile is not None:
        out.append(skip('decay', 'the commands are a stored profile, not the law'))
    elif law.pump is not None:
        out.append(skip('decay', 'law pump: no averaged decay rate to hold it to (its '
                        'bang-bang pumping saturates the band); its commands are replayed'))
    elif law.config.law not in MANIFOLD_LAWS:
        out.append(Finding('decay', True, f'not checked for the {law.config.law} law: a '
                           'baseline, whose slow decay (predicted '
                           f'{law.predicted_decay_per_orbit:.3g} rad^-2/orbit) the check does '
                           'not hold it to', skipped=True))
    elif plant.faults.active():
        out.append(skip('decay', 'faults injected (' + '; '.join(plant.faults.active()) + ')'))
    elif steps_recorded(run, plant) < steps_for_orbits(plant, MIN_DECAY_ORBITS):
        out.append(skip('decay', f'{steps_recorded(run, plant)} steps ({orbits:.4g} orbits) '
                        f'recorded, fewer than the {steps_for_orbits(plant, MIN_DECAY_ORBITS)} '
                        f'of {MIN_DECAY_ORBITS:g} orbits'))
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
            out.append(skip('decay', 'the schedule predicts no decay (lambda >= 0 at n_bar = '
                            '0) over part of the recorded amplitudes'))
        else:
            out.append(Finding('decay', abs(ratio - 1.0) <= DECAY_RTOL,
                               f'amplitude clock runs at {ratio:.4f} x the scheduled '
                               f'prediction (tolerance {DECAY_RTOL:.0%})'))
    return out


def check_length(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    """The planned length (``stop_after_steps``) against the recorded states."""
    planned = plant.stop_after_steps
    if planned == 0:
        return skip('planned length', 'stop_after_steps is 0 (the run went on until it was '
                    'shut down)')
    orbits = planned * plant.physics_period / plant.system.orbit_period
    last = int(run.state_stamps_ns[-1]) if run.state_stamps_ns.size else None
    if last != planned * period_ns:
        where = 'no state' if last is None else \
            f'the states stop at step {last / period_ns:.6g} (t = {last / 1e9:g} s)'
        return Finding('planned length', False, f'cut short or overrun: {where} of '
                       f'{planned} planned ({orbits:.4g} orbits)')
    return Finding('planned length', True, f'{planned} steps recorded as planned '
                   f'({orbits:.4g} orbits)')


def check_law_record(run: RunRecord, law: TensionLaw) -> Finding:
    """The law record equals the law derived again from the recorded parameters."""
    if run.law_record is None:
        return Finding('law record', False, 'the bag has no law record')
    derived = json.loads(json.dumps(law.summary(), allow_nan=False))
    differ = sorted(k for k in set(derived) | set(run.law_record)
                    if derived.get(k) != run.law_record.get(k))
    if differ:
        return Finding('law record', False, f'differs from the law the recorded parameters '
                       f'derive, in {shorten(", ".join(differ))}')
    return Finding('law record', True, f'equals the {law.config.law} law derived from the '
                   'recorded parameters')


def check_start(run: RunRecord, plant: PlantConfig) -> Finding:
    """The first true state is equilibrium + ``initial_offset`` at t = 0, bit for bit."""
    expected = Plant(plant).state
    first = tuple(float(v) for v in run.truth[0])
    if int(run.state_stamps_ns[0]) != 0 or first != expected:
        differ = [f'{n} {got!r} (expected {want!r})' for n, got, want in
                  zip(STATE_NAMES, first, expected) if got != want]
        return Finding('initial offset', False, f'first state at {int(run.state_stamps_ns[0])}'
                       f' ns: {shorten("; ".join(differ) or "stamp not 0")}')
    return Finding('initial offset', True, 'first state = equilibrium + initial_offset, '
                   'bit for bit')


def check_mode(run: RunRecord, plant: PlantConfig) -> Finding:
    """lockstep: every state but the last answered; realtime: wall pacing of the states."""
    if plant.mode == 'lockstep':
        answered = set(run.command_stamps_ns.tolist())
        missing = [k for k, t in enumerate(run.state_stamps_ns[:-1].tolist())
                   if t not in answered]
        if missing:
            return Finding('mode', False, f'lockstep, but {len(missing)} state(s) are '
                           f'unanswered; first: state {missing[0]}')
        return Finding('mode', True, 'lockstep: one command per state')
    if RECORDER_NODE not in run.parameters:
        return skip('mode', f'{plant.mode}: an offline bag (no recorder) has no wall clock')
    sent = run.state_publish_ns
    if sent is None or sent.size < 3 or (sent < 0).any():
        return Finding('mode', False, f'{plant.mode}, but the states carry no send times')
    planned = plant.physics_period / plant.time_scale
    spacing = float(np.median(np.diff(sent))) / 1e9
    low, high = PACING_RANGE
    if not low * planned <= spacing <= high * planned:
        return Finding('mode', False, f'{plant.mode}: states {spacing:.4g} s of wall time '
                       f'apart (median), planned {planned:.4g} s')
    return Finding('mode', True, f'{plant.mode}: states {spacing:.4g} s of wall time apart '
                   f'(median; planned {planned:.4g} s)')


def check_recovered(run: RunRecord) -> Finding:
    mark = run.recovered
    if mark is None:
        return Finding('recovered', True, 'no: the bag is as its writer closed it')
    return Finding('recovered', True, 'repaired by tether-hil bag recover ('
                   f'{shorten(mark.get("messages_kept", "?"), 20)} messages kept, '
                   f'{shorten(mark.get("bytes_dropped", "?"), 20)} bytes dropped): the run\'s '
                   'end may be missing', warning=True)


def check_run(run: RunRecord, progress: Optional[Progress] = None) -> list[Finding]:
    """All replay checks (``progress(done, total)`` per check); a parameter set that does
    not configure the rig is a failed check, not an error."""
    try:
        plant, law = configs(run)
    except (TetherHilError, ValueError) as err:  # the config classes raise ValueError too
        return [check_recovered(run), Finding('parameters', False, shorten(str(err)))]
    period_ns = plant.step_ns  # the control period, or 1 / plant_rate
    findings = [check_recovered(run), check_length(run, plant, period_ns)]
    findings += check_continuity(run, period_ns)
    if run.states.shape[0] < 2:
        return findings
    checks: list[Callable[[], Any]] = [
        lambda: check_law_record(run, law), lambda: check_start(run, plant),
        lambda: check_mode(run, plant), lambda: check_integrity(run, plant, period_ns),
        lambda: (check_controller(run, law) if run.profile is None
                 else check_profile(run, plant, period_ns)),
        lambda: check_plant(run, plant, period_ns), lambda: check_sensor(run, plant),
        lambda: check_command_path(run, plant, period_ns),
        lambda: check_physics(run, plant, law)]
    for k, check in enumerate(checks):
        if progress is not None:
            progress(k, len(checks))
        found = check()
        findings += found if isinstance(found, list) else [found]
    if progress is not None:
        progress(len(checks), len(checks))
    return findings


@dataclass(frozen=True)
class CheckReport:
    """What ``tether-hil bag check`` reports: the findings, and whether all hold."""

    directory: Path
    findings: list[Finding] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.findings)

    def counts(self) -> dict[str, int]:
        statuses = [f.status for f in self.findings]
        return {s.lower(): statuses.count(s) for s in ('PASS', 'FAIL', 'SKIP', 'WARN')}

    def summary_line(self) -> str:
        c = self.counts()
        return (f'{c["pass"]} passed, {c["fail"]} failed, {c["skip"]} skipped, '
                f'{c["warn"]} warning(s)')

    def as_dict(self) -> dict[str, Any]:
        """Typed, JSON-ready: path, ok, counts, findings (check, status, ok, detail)."""
        return {'path': str(self.directory), 'ok': self.ok, 'counts': self.counts(),
                'findings': [f.as_dict() for f in self.findings]}


def check_bag(directory: str | Path, progress: Optional[PhaseProgress] = None) -> CheckReport:
    """Read the bag at ``directory`` and run every check. ``progress(label, unit)`` gives
    a progress callback per phase (reading, decoding, checks), or None."""
    run = load_run(directory, progress)
    return CheckReport(Path(directory), check_run(
        run, None if progress is None else progress('checking', 'checks')))
