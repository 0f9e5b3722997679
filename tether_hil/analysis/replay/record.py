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
from tether_hil.analysis.replay.state_record import NOT_NAMED, StateStreams
from tether_hil.bag.format import shorten
from tether_hil.offline.trajectory import Trajectory
from tether_rig import pairing
from tether_rig.errors import ConfigError, DamagedBagError
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE
from tether_rig.params import SHARED_PARAMS, recorded_values
from tether_rig.sections import rig_namespace, rig_topic
from tether_sim.model import model_error
from tether_sim.params import PLANT_PARAMS, PlantConfig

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
    # the rig's run-time parameter changes (tether_rig.changes records), as recorded
    parameter_changes: tuple[Mapping[str, Any], ...] = ()
    foreign_changes: int = 0  # records on tether/parameter_changes not the rig's nodes'
    first_foreign_change: str = ''  # why the first of them is not
    states_sealed: bool = False  # the plant sealed its states (false: a bag from before)
    # topic -> recorded states not sealed by the plant (left out of the arrays above)
    foreign_states: Mapping[str, int] = field(default_factory=dict)
    first_foreign_state: str = ''  # what the first of them was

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


EXTERNAL = ('external controller: it declares none of the rig\'s laws (no tether_controller '
            'parameters recorded)')


def replayable(run: RunRecord) -> bool:
    """Whether the bag's commands come from a law the checks can replay: the rig's
    controller, or an external one declaring one of the rig's laws."""
    return not run.external or run.law_declared


def plant_config(run: RunRecord) -> PlantConfig:
    """The recorded plant (ConfigError if the bag records none)."""
    if PLANT_NODE not in run.parameters:
        raise ConfigError(f'the bag records no parameters of {PLANT_NODE}')
    return PlantConfig.from_values(
        recorded_values(run.parameters[PLANT_NODE], SHARED_PARAMS + PLANT_PARAMS))


def configs(run: RunRecord) -> tuple[PlantConfig, TensionLaw]:
    """The recorded plant and law. An external controller that declares no law gets the
    rig's default law on the plant's physics: a reference for the metrics (its a1, its
    nominal tension), never replayed. The plant's physics may differ from the controller's
    (a model error, :func:`tether_sim.model.model_error`), but not its equilibrium."""
    plant = plant_config(run)
    if not run.external and CONTROLLER_NODE not in run.parameters:
        raise ConfigError(f'the bag records no parameters of {CONTROLLER_NODE}')
    source = run.parameters[CONTROLLER_NODE if run.law_declared else PLANT_NODE]
    controller = ControllerConfig.from_values(
        recorded_values(source, SHARED_PARAMS + CONTROLLER_PARAMS))
    model_error(plant.system, controller.system)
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

    States (both topics) are the plant's only if sealed with its recorded token, once the
    bag holds any sealed one (a bag from before the state seal: every state is the
    plant's); the others are counted in ``foreign_states`` and left out.
    """
    from tether_rig import messages as msgs

    state_topic, command_topic = msgs.STATE_TOPIC.lstrip('/'), msgs.COMMAND_TOPIC.lstrip('/')
    true_topic = msgs.STATE_TRUE_TOPIC.lstrip('/')
    diagnostics_topic = msgs.DIAGNOSTICS_TOPIC.lstrip('/')
    changes_topic = msgs.PARAMETER_CHANGES_TOPIC.lstrip('/')
    changes: list[Mapping[str, Any]] = []
    foreign_changes, first_foreign_change = 0, ''
    statuses: dict[str, dict[str, Any]] = {}
    foreign_statuses = 0
    instances: dict[str, int] = {}  # controller instance -> its sealed commands
    # (bags name topics fully qualified: /tether/state)
    cstamps, commands = [], []
    repeated = foreign = 0
    first_foreign = ''
    answered: dict[int, float] = {}
    plant_token = parameters.get(PLANT_NODE, {}).get('pairing_token')  # None: before pairing
    seal_off = parameters.get(PLANT_NODE, {}).get('command_seal') == 'off'
    token = None if seal_off else plant_token  # the open bench: every command counts as
    # the controller's (the plant seals its states all the same)
    streams = StateStreams(plant_token if isinstance(plant_token, str) else None, where)
    command_published: list[int] = []
    for i, item in enumerate(messages):
        topic, data = item[0], item[1]
        name = topic.lstrip('/')
        if progress is not None and i % 10_000 == 0:
            progress(i, total)
        if name == diagnostics_topic:
            foreign_statuses += rig_statuses(data, token, statuses)
            continue
        if name == changes_topic:
            change, why = parameter_change(data, topic, token)
            if change is not None:
                changes.append(change)
            else:
                foreign_changes += 1
                first_foreign_change = first_foreign_change or why
            continue
        try:
            if name in (state_topic, true_topic):
                msg = msgs.deserialize(data, topic)
            elif name == command_topic:
                msg = msgs.deserialize(data, topic)
                instance = None if token is None else sealed_instance(token, msg)
                sealed = token is None or instance is not None
                if sealed:
                    stamp, tension = msgs.msg_to_command(msg)
        except Exception as err:  # noqa: BLE001 (whatever the decoder says, the bag is bad)
            raise DamagedBagError(f'{where}: message {i} on {topic} is malformed or does not '
                                  f'decode: {type(err).__name__}: {shorten(str(err))}') from err
        if name in (state_topic, true_topic):
            streams.add(i, topic, msg, item[2] if len(item) > 2 else -1)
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
    found = streams.finish()
    stamps, truth = found['stamps'], found['truth']
    true_states = requested = applied_stamps = None
    if truth:
        missing = ((math.nan,) * 6, math.nan, NOT_NAMED)  # a state without its true state
        true_states = np.array([truth.get(s, missing)[0] for s in stamps]).reshape(-1, 6)
        requested = np.array([truth.get(s, missing)[1] for s in stamps])
        applied_stamps = np.array([truth.get(s, missing)[2] for s in stamps], dtype=np.int64)
        if (applied_stamps == NOT_NAMED).all():  # lockstep, or from before plant_rate
            applied_stamps = None
    return RunRecord(parameters, np.array(stamps, dtype=np.int64),
                     np.array(found['states'], dtype=float).reshape(-1, 6),
                     np.array(found['applied']), np.array(cstamps, dtype=np.int64),
                     np.array(commands), found['resent'], repeated, true_states, requested,
                     np.array(found['published'], dtype=np.int64),
                     sealed=token is not None, foreign_commands=foreign,
                     first_foreign=first_foreign, applied_stamps=applied_stamps,
                     command_publish_ns=np.array(command_published, dtype=np.int64),
                     seal_off=seal_off, statuses=statuses, foreign_statuses=foreign_statuses,
                     instance_commands=instances, parameter_changes=tuple(changes),
                     foreign_changes=foreign_changes,
                     first_foreign_change=first_foreign_change,
                     states_sealed=found['states_sealed'],
                     foreign_states=found['foreign_states'],
                     first_foreign_state=found['first_foreign_state'], **extra)


def parameter_change(data: bytes, topic: str, token: Optional[str]
                     ) -> tuple[Optional[dict[str, Any]], str]:
    """A recorded change record (:func:`tether_rig.changes.parse`), or (None, why not)."""
    from tether_rig import changes
    from tether_rig import messages as msgs

    try:
        text = msgs.deserialize(data, topic).data
    except Exception as err:  # noqa: BLE001 (not the rig's: its nodes publish well-formed ones)
        return None, f'does not decode ({type(err).__name__})'
    change, why = changes.parse(text, token)
    return change, '' if change is not None else f'{shorten(text, 60)}: {why}'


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
    """The :class:`RunRecord` of a bag read by :func:`tether_hil.bag.read_bag`, its topics
    read under the namespace the rig ran in (:func:`tether_rig.sections.rig_namespace`)."""
    namespace = rig_namespace(recorded.topics)
    return run_from_messages(recorded.parameters,
                             ((rig_topic(m.topic, namespace), m.data, m.publish_time_ns)
                              for m in recorded.messages),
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
    truth = plant_config(run).system
    return Trajectory(run.state_stamps_ns - run.state_stamps_ns[0], run.truth, commanded,
                      run.applied[1:], clamped, run.states,
                      None if truth == law.system else truth)
