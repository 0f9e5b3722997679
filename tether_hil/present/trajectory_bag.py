"""Write an offline closed-loop run as a bag, laid out as the recorder writes a HIL run.

Per step: /clock, tether/state_true, tether/state (measured), then the tension command
answering it, all logged at the simulation time of the state, as the plant publishes them,
so ``tether-hil bag check`` and ``plot`` treat ``simulate --bag`` and ``run`` bags alike.
The plant's recorded ``stop_after_steps`` is the number of steps simulated (the planned
length that ``bag check`` holds the bag to).

The commands are sealed (:mod:`tether_rig.pairing`) with the recorded ``pairing_token``, by
the controller instance ``OFFLINE_INSTANCE``, and the states as the plant seals them.

With a ``view`` (:class:`tether_hil.present.view.ViewConfig`, ``simulate --bag DIR --view``) the
bag also holds what the view node would publish, ``tether/markers`` and
``tether/view_signals``, for one state in :func:`view_stride` (at most ``MAX_VIEWS`` a
bag, the trail made of those states), logged after that state: so an offline bag opens in
Foxglove with the layout of ``docs/foxglove`` too.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Optional

from tether_controller.law import TensionLaw
from tether_controller.params import controller_values
from tether_hil.bag import (LAW_RECORD, PARAMETERS_RECORD, PLATFORM_RECORD, BagWriter,
                            law_metadata, parameters_metadata)
from tether_hil.bag.platform import platform_metadata
from tether_hil.bag.topics import bag_topic
from tether_hil.offline.trajectory import Trajectory
from tether_hil.present.scene import FRAME_ID, Scene
from tether_hil.present.view import ViewConfig, view_signals
from tether_rig import messages, pairing
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE
from tether_sim.params import plant_values

OFFLINE_INSTANCE = 'simulate'  # the instance id of the offline controller's seals
MAX_VIEWS = 2000  # views in an offline bag: a smooth playback, a bag of a few MB


def view_stride(states: int, limit: int = MAX_VIEWS) -> int:
    """Steps between two views of an offline bag: every state up to ``limit`` of them."""
    return max(1, math.ceil(states / limit))


def recorded_parameters(params_file: Path) -> dict[str, dict]:
    """Each node's resolved parameters from ``params_file``, as a bag records them."""
    return {PLANT_NODE: plant_values(params_file),
            CONTROLLER_NODE: controller_values(params_file)}


def write_trajectory(directory: Path, traj: Trajectory, law: TensionLaw,
                     parameters: Mapping[str, Mapping[str, Any]],
                     overwrite: bool = False, view: Optional[ViewConfig] = None,
                     records: Optional[Mapping[str, Mapping[str, str]]] = None) -> Path:
    """The bag of ``traj`` in ``directory``; ``records``: further metadata records (bound
    like the others), e.g. the profile of an optimal run."""
    topics = [bag_topic(t, messages.rig_qos(topic=t)) for t in (
        messages.CLOCK_TOPIC, messages.STATE_TRUE_TOPIC, messages.STATE_TOPIC,
        messages.COMMAND_TOPIC)]
    view_topics = [bag_topic(t, messages.view_qos()) for t in (
        messages.MARKERS_TOPIC, messages.VIEW_SIGNALS_TOPIC)] if view is not None else []
    planned = dict(parameters)  # the offline run was planned for the steps it ran
    planned[PLANT_NODE] = dict(planned[PLANT_NODE], stop_after_steps=int(traj.commanded.size))
    metadata = {PARAMETERS_RECORD: parameters_metadata(planned),
                LAW_RECORD: law_metadata(law.summary()), PLATFORM_RECORD: platform_metadata(),
                **(records or {})}
    clock, true, state, command = (t.name for t in topics)
    measured = traj.states if traj.measured is None else traj.measured
    token = parameters[PLANT_NODE]['pairing_token']
    scene = Scene(view.scene) if view is not None else None
    stride = view_stride(len(traj.stamps_ns))
    markers, signals = (t.name for t in view_topics) if view_topics else (None, None)
    with BagWriter(directory, topics + view_topics, metadata=metadata,
                   overwrite=overwrite) as writer:
        applied = requested = 0.0
        for k, stamp in enumerate(traj.stamps_ns.tolist()):
            writer.write(clock, messages.serialize(messages.clock_msg(stamp)), stamp)
            for topic, msg in ((true, messages.state_to_msg(traj.states[k], stamp, applied,
                                                            requested)),
                               (state, messages.state_to_msg(measured[k], stamp, applied))):
                messages.seal_state(msg, token, topic)
                writer.write(topic, messages.serialize(msg), stamp)
            if scene is not None and (k % stride == 0 or k == len(traj.stamps_ns) - 1):
                writer.write(markers, messages.serialize(messages.markers_to_msg(
                    scene.update(traj.states[k]), stamp, FRAME_ID)), stamp)
                writer.write(signals, messages.serialize(messages.view_signals_msg(
                    view_signals(traj.states[k], applied, view.system, view.limits),
                    stamp)), stamp)
            if k < traj.commanded.size:
                tension = float(traj.commanded[k])
                writer.write(command, messages.serialize(messages.command_to_msg(
                    tension, stamp, pairing.seal(token, OFFLINE_INSTANCE, stamp, tension))),
                    stamp)
                applied, requested = float(traj.applied[k]), float(traj.commanded[k])
        return writer.path
