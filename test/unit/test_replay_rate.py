"""bag check's replay of a physics-rate realtime run (plant_rate above 1/control_period,
a controller on its own clock), on a synthetic record built with the pure core."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from tether_controller.law import derive
from tether_controller.params import CONTROLLER_PARAMS, ControllerConfig
from tether_controller.safe import safe_command
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import NOT_NAMED, RunRecord
from tether_rig.names import CONTROLLER_NODE, NO_COMMAND, PLANT_NODE
from tether_rig.params import SHARED_PARAMS, recorded_values
from tether_sim.params import PLANT_PARAMS, PlantConfig
from tether_sim.plant import Plant

STEPS = 60
TICK = 5  # physics steps per control period (plant_rate 1 Hz, control_period 5 s)
ARRIVAL = 2  # a command computed at state j is held from state j + ARRIVAL on
PARAMETERS = {
    PLANT_NODE: {'mode': 'realtime', 'plant_rate': 1.0, 'stop_after_steps': STEPS,
                 'initial_offset': [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]},
    CONTROLLER_NODE: {'mode': 'realtime'},
}


def synthetic_run() -> RunRecord:
    """What the realtime rig records: a state per physics step, a command every TICK
    steps from the latest state, held from its arrival, each step naming it."""
    plant_cfg = PlantConfig.from_values(recorded_values(PARAMETERS[PLANT_NODE],
                                                        SHARED_PARAMS + PLANT_PARAMS))
    law = derive(ControllerConfig.from_values(recorded_values(
        PARAMETERS[CONTROLLER_NODE], SHARED_PARAMS + CONTROLLER_PARAMS)))
    plant = Plant(plant_cfg)
    stamps, states, applied, requested = [0], [plant.state], [0.0], [0.0]
    sources = [NO_COMMAND]
    cstamps, commands, pending = [], [], []
    held = None
    for j in range(STEPS):
        if j % TICK == 1:  # the controller's tick: the latest state it has is j
            tension = safe_command(law, plant.measured).tension
            cstamps.append(plant.stamp_ns)
            commands.append(tension)
            pending.append((j + ARRIVAL, plant.stamp_ns, tension))
        while pending and pending[0][0] <= j:
            _, stamp, tension = pending.pop(0)
            held = (stamp, tension)
        tension, stamp = (plant.nominal_tension, NO_COMMAND) if held is None \
            else held[::-1]
        report = plant.step(tension)
        stamps.append(plant.stamp_ns)
        states.append(plant.state)
        applied.append(report.applied_tension)
        requested.append(tension)
        sources.append(stamp)
    states = np.array(states)
    return RunRecord(PARAMETERS, np.array(stamps, dtype=np.int64), states, np.array(applied),
                     np.array(cstamps, dtype=np.int64), np.array(commands),
                     true_states=states.copy(), requested=np.array(requested),
                     state_publish_ns=np.arange(STEPS + 1, dtype=np.int64) * 10**9,
                     law_record=json.loads(json.dumps(law.summary())), sealed=False,
                     applied_stamps=np.array(sources, dtype=np.int64))


def findings(run: RunRecord) -> dict:
    return {f.check: f for f in check_run(run)}


def test_a_physics_rate_run_passes_every_replay_check():
    run = synthetic_run()
    found = findings(run)
    failed = [f.line() for f in found.values() if not f.ok]
    assert failed == []
    assert 'one every 1000000000 ns' in found['continuity'].detail  # a state per physics step
    assert found['controller replay'].detail == \
        f"{STEPS // TICK} commands recomputed bit for bit from the bag's law record"
    assert found['plant replay'].detail.startswith(f'{STEPS} steps re-integrated')
    assert found['planned length'].ok and not found['planned length'].skipped
    assert found['tensions explained'].detail.startswith(
        f'{STEPS} steps: {STEPS - 1 - ARRIVAL} under the recorded command they name')


def test_a_step_under_another_command_than_it_names_fails():
    run = synthetic_run()
    sources = run.applied_stamps.copy()
    k = int(np.flatnonzero(sources > 0)[0])
    sources[k] = 0  # names the first command, but the tension is another one's
    assert not findings(dataclasses.replace(run, applied_stamps=sources))[
        'tensions explained'].ok
    sources[k] = 123  # names a command that was never recorded
    detail = findings(dataclasses.replace(run, applied_stamps=sources))[
        'tensions explained'].detail
    assert 'is not recorded' in detail


def test_an_unnamed_step_must_be_the_nominal_tension():
    run = synthetic_run()
    sources = run.applied_stamps.copy()
    sources[-1] = NO_COMMAND
    found = findings(dataclasses.replace(run, applied_stamps=sources))
    assert not found['tensions explained'].ok
    assert 'without a command' in found['tensions explained'].detail
    sources[-1] = NOT_NAMED  # a state whose true state names nothing
    detail = findings(dataclasses.replace(run, applied_stamps=sources))[
        'tensions explained'].detail
    assert 'names no applied command' in detail


@pytest.mark.parametrize('edit, check', [
    ('commands', 'controller replay'), ('true_states', 'plant replay')])
def test_an_edited_command_or_state_fails_its_replay(edit, check):
    run = synthetic_run()
    values = getattr(run, edit).copy()
    values[3] += 1e-6  # a command's tension [N], or a true state's phi [rad]
    assert not findings(dataclasses.replace(run, **{edit: values}))[check].ok
