"""The run record: what a bag says happened, read into arrays (:class:`RunRecord`) through
:mod:`tether_rig.messages`, the one message-conversion module; the checks are in
:mod:`tether_hil.analysis.replay.checks`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

import numpy as np

from tether_controller.law import TensionLaw, derive
from tether_controller.params import CONTROLLER_PARAMS, ControllerConfig
from tether_controller.safe import safe_command
from tether_hil.analysis.replay.diagnostics import rig_statuses
from tether_hil.bag.format import shorten
from tether_hil.offline.trajectory import Trajectory
from tether_rig import pairing
from tether_rig.errors import ConfigError, DamagedBagError
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE
from tether_rig.params import SHARED_PARAMS, recorded_values
from tether_sim.params import PLANT_PARAMS, PlantConfig

NOT_NAMED = -2  # applied_stamps: the state's tether/state_true names no command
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
    platform: Optional[Mapping[str, Any]] = None  # the machine the bag was made on; None:
    # not recorded (a bag from before the platform record)
    sealed: bool = False  # the bag records a pairing_token: commands are sealed
    foreign_commands: int = 0  # recorded commands not sealed by the run's controller
    first_foreign: str = ''  # what the first of them was
    # (N,) stamp of the command requested over the step to each state, NO_COMMAND (-1):
    # none, the nominal tension; NOT_NAMED (-2): that state names none. None: no state
    # names one (lockstep, or a bag from before plant_rate)
    applied_stamps: Optional[np.ndarray] = None
    command_publish_ns: Optional[np.ndarray] = None  # (M,) wall send time of each command
    seal_off: bool = False  # the plant ran with command_seal: off (the open bench)
    # node name -> the values of its last /diagnostics status (typed: typed_value) that
    # the rig's node sealed (bags without pairing: the last under its name)
    statuses: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    foreign_statuses: int = 0  # /diagnostics statuses under a rig node's name it did not seal
    # sealed commands per controller instance (a second instance's the plant may refuse)
    instance_commands: Mapping[str, int] = field(default_factory=dict)

    @property
    def external(self) -> bool:
        """The plant was driven by a controller brought to the rig (``controller:
        external``), not the rig's own."""
        return self.parameters.get(PLANT_NODE, {}).get('controller') == 'external'

    @property
    def law_declared(self) -> bool:
        """The bag records a controller's parameters (the rig's, or an external one's
        declaring one of the rig's laws): its commands can be replayed."""
        return CONTROLLER_NODE in self.parameters

    @property
    def refusable_commands(self) -> int:
        """The recorded commands the plant may have refused as foreign: the unsealed ones
        and those of every controller instance but the one that sealed the most."""
        counts = sorted(self.instance_commands.values())
        return self.foreign_commands + sum(counts[:-1])

    @property
    def plant_refusals(self) -> Optional[int]:
        """The foreign commands the plant says it refused (its last sealed status); None if
        it recorded no such count."""
        value = self.statuses.get(PLANT_NODE, {}).get('foreign_commands')
        return value if isinstance(value, int) and not isinstance(value, bool) \
            and value >= 0 else None

    @property
    def truth(self) -> np.ndarray:
        """The true states, or the measured ones for a bag without tether/state_true."""
        return self.states if self.true_states is None else self.true_states


def configs(run: RunRecord) -> tuple[PlantConfig, TensionLaw]:
    """The recorded plant and law. An external controller that declares no law gets the
    rig's default law on the plant's physics: a reference for the metrics (its a1, its
    nominal tension), never replayed."""
    needed = (PLANT_NODE,) if run.external else (PLANT_NODE, CONTROLLER_NODE)
    for node in needed:
        if node not in run.parameters:
            raise ConfigError(f'the bag records no parameters of {node}')
    plant = PlantConfig.from_values(
        recorded_values(run.parameters[PLANT_NODE], SHARED_PARAMS + PLANT_PARAMS))
    source = run.parameters[CONTROLLER_NODE if run.law_declared else PLANT_NODE]
    controller = ControllerConfig.from_values(
        recorded_values(source, SHARED_PARAMS + CONTROLLER_PARAMS))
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
    diagnostics_topic = msgs.DIAGNOSTICS_TOPIC.lstrip('/')
    statuses: dict[str, dict[str, Any]] = {}
    foreign_statuses = 0
    instances: dict[str, int] = {}  # controller instance -> its sealed commands
    # (bags name topics fully qualified: /tether/state)
    stamps, states, applied, cstamps, commands = [], [], [], [], []
    truth: dict[int, tuple[tuple, float, int]] = {}  # stamp -> (true state, requested T,
    # stamp of the requested command or NO_COMMAND, NOT_NAMED)
    resent = repeated = foreign = 0
    first_foreign = ''
    answered: dict[int, float] = {}
    token = parameters.get(PLANT_NODE, {}).get('pairing_token')  # None: before pairing
    seal_off = parameters.get(PLANT_NODE, {}).get('command_seal') == 'off'
    if seal_off:
        token = None  # the open bench: every command counts as the controller's
    published: list[int] = []
    command_published: list[int] = []
    for i, item in enumerate(messages):
        topic, data = item[0], item[1]
        name = topic.lstrip('/')
        if progress is not None and i % 10_000 == 0:
            progress(i, total)
        if name == diagnostics_topic:
            foreign_statuses += rig_statuses(data, token, statuses)
            continue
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
                instance = None if token is None else sealed_instance(token, msg)
                sealed = token is None or instance is not None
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
            if instance is not None:
                instances[instance] = instances.get(instance, 0) + 1
            if answered.get(stamp) == tension:
                repeated += 1
                continue
            answered[stamp] = tension
            cstamps.append(stamp)
            commands.append(tension)
            command_published.append(item[2] if len(item) > 2 else -1)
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
                     first_foreign=first_foreign, applied_stamps=applied_stamps,
                     command_publish_ns=np.array(command_published, dtype=np.int64),
                     seal_off=seal_off, statuses=statuses, foreign_statuses=foreign_statuses,
                     instance_commands=instances, **extra)


def sealed_instance(token: str, msg) -> Optional[str]:
    """The controller instance that sealed a recorded command with ``token``; None if the
    message is not laid out as a command or not sealed with ``token``."""
    from tether_rig import messages as msgs

    try:
        stamp, tension, seal = msgs.command_fields(msg)
    except ValueError:
        return None
    return pairing.sealed_by(token, seal, stamp, tension)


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
                             profile=recorded.profile, platform=recorded.platform)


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
    if run.external and not run.law_declared:  # no law to ask: a command at a limit is
        limits = law.config.limits  # taken as clamped
        clamped = np.isin(-commanded, (limits.tension_min, limits.tension_max))
    else:
        clamped = np.array([run.profile is None and law.config.law != 'mpc'  # a plan
                            and safe_command(law, tuple(x)).clamped  # in the band
                            for x in run.states[:-1]], dtype=bool)
    return Trajectory(run.state_stamps_ns - run.state_stamps_ns[0], run.truth, commanded,
                      run.applied[1:], clamped, run.states)
