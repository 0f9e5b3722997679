"""tether_hil.present.bag_plot on synthetic bags whose envelope follows the law's prediction
exactly."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from tether_controller.law import derive
from tether_controller.params import CONTROLLER_PARAMS, ControllerConfig
from tether_hil import bag
from tether_hil.present import bag_plot
from tether_rig.messages import STATE_TOPIC as RELATIVE_STATE_TOPIC
from tether_rig.params import SHARED_PARAMS, resolve

TS = get_typestore(Stores.ROS2_JAZZY)
STATE_TOPIC = '/' + RELATIVE_STATE_TOPIC  # bags name topics fully qualified
JOINT_STATE = 'sensor_msgs/msg/JointState'
PERIOD_S = 5.0


def default_summary() -> tuple[dict, dict]:
    values = resolve(SHARED_PARAMS + CONTROLLER_PARAMS, {}, 'tether_controller')
    return derive(ControllerConfig.from_values(values)).summary(), values


def state_cdr(t_s: float, position, velocity, tension: float) -> bytes:
    sec = int(t_s)
    msg = TS.types[JOINT_STATE](
        header=TS.types['std_msgs/msg/Header'](
            stamp=TS.types['builtin_interfaces/msg/Time'](
                sec=sec, nanosec=int(round((t_s - sec) * 1e9))), frame_id=''),
        name=['phi', 'theta', 'length'], position=np.array(position, dtype=float),
        velocity=np.array(velocity, dtype=float), effort=np.array([0.0, 0.0, tension]))
    return bytes(TS.serialize_cdr(msg, JOINT_STATE))


def write_run(directory: Path, law: dict, controller: dict, orbits: float = 2.0,
              theta_eq: float = 0.0, a0: float = math.radians(10.0),
              decay: float | None = None) -> Path:
    """phi = A cos(a1 t), 1/A^2 growing by ``decay`` per orbit (default: the prediction).

    theta and l oscillate around the equilibrium.
    """
    a1, rate = law['a1'], law['orbit_rate']
    decay = law['predicted_decay_per_orbit'] if decay is None else decay
    n = int(orbits * 2.0 * math.pi / rate / PERIOD_S)
    definition = TS.generate_msgdef(JOINT_STATE, ros_version=2)[0]
    qos = bag.qos_yaml([bag.QosProfile('reliable', 'volatile', 'keep_last', 10)])
    topic = bag.TopicSpec(STATE_TOPIC, JOINT_STATE, definition, qos)
    metadata = {bag.LAW_RECORD: bag.law_metadata(law),
                bag.PARAMETERS_RECORD: bag.parameters_metadata({'tether_controller':
                                                                controller})}
    with bag.BagWriter(directory, [topic], metadata=metadata) as writer:
        for k in range(n):
            t = k * PERIOD_S
            amp = 1.0 / math.sqrt(1.0 / a0 ** 2 + decay * t * rate / (2.0 * math.pi))
            phi, wphi = amp * math.cos(a1 * t), -a1 * amp * math.sin(a1 * t)
            theta = theta_eq + 0.02 * math.sin(2.0 * rate * t)
            length = controller['nominal_length'] + 30.0 * math.sin(rate * t)
            tension = law['nominal_tension_N'] - 20.0 * math.sin(rate * t)  # T < 0 pulls
            data = state_cdr(t, [phi, theta, length], [wphi, 0.0, 0.0], tension)
            writer.write(STATE_TOPIC, data, k)
    return directory


def test_series_envelope_matches_the_prediction(tmp_path):
    law, values = default_summary()
    s = bag_plot.series(bag.read_bag(write_run(tmp_path / 'run', law, values)))
    assert s['orbits'][-1] == pytest.approx(2.0, abs=0.01)
    assert s['amplitude_deg'][0] == pytest.approx(10.0)
    np.testing.assert_allclose(s['amplitude_deg'], s['predicted_deg'], rtol=1e-9)
    assert s['amplitude_deg'][-1] == pytest.approx(5.395, abs=1e-3)  # 1/A^2 + 40 per orbit
    assert np.max(s['pull_N']) == pytest.approx(-law['nominal_tension_N'] + 20.0, rel=1e-3)
    assert np.max(np.abs(s['theta_offset_deg'])) == pytest.approx(math.degrees(0.02), rel=1e-3)
    assert np.max(np.abs(s['length_offset_m'])) == pytest.approx(30.0, rel=1e-3)


def test_inward_theta_offset_wraps_around_pi(tmp_path):
    law, values = default_summary()
    law = {**law, 'equilibrium': 'inward'}
    s = bag_plot.series(bag.read_bag(write_run(tmp_path / 'in', law, values, orbits=0.3,
                                               theta_eq=math.pi)))
    assert np.max(np.abs(s['theta_offset_deg'])) < 1.2  # not ~ +-180 deg


def test_growing_amplitude_has_no_prediction_past_the_blow_up(tmp_path):
    law, values = default_summary()
    law = {**law, 'predicted_decay_per_orbit': -20.0}  # 1/A^2 hits 0 after 1/(A0^2 20) orbits
    s = bag_plot.series(bag.read_bag(write_run(tmp_path / 'grow', law, values, orbits=2.0,
                                               a0=math.radians(20.0), decay=0.0)))
    assert np.isnan(s['predicted_deg'][-1]) and not np.isnan(s['predicted_deg'][0])


def test_plot_bag_writes_a_png(tmp_path):
    law, values = default_summary()
    run = write_run(tmp_path / 'run', law, values)
    out = bag_plot.plot_bag(run, tmp_path / 'run.png')
    data = out.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20_000


def test_series_needs_the_law(tmp_path):
    definition = TS.generate_msgdef(JOINT_STATE, ros_version=2)[0]
    qos = bag.qos_yaml([bag.QosProfile('reliable', 'volatile', 'keep_last', 10)])
    topic = bag.TopicSpec(STATE_TOPIC, JOINT_STATE, definition, qos)
    bag.BagWriter(tmp_path / 'bare', [topic], metadata={}).close()
    with pytest.raises(ValueError, match='no tether_hil.law record'):
        bag_plot.series(bag.read_bag(tmp_path / 'bare'))
