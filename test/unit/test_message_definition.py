"""``messages.message_definition`` needs no ament index (the README's colcon recipe); a state
read from its CDR bytes (``messages.state_cdr_fields``) is the state rclpy reads."""
import importlib.util
import json
import os
import subprocess
import sys

import pytest

from tether_rig import messages

TOPICS = (messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC, messages.COMMAND_TOPIC,
          messages.DIAGNOSTICS_TOPIC, messages.CLOCK_TOPIC)
PRINT_DEFINITIONS = ('import json; from tether_rig import messages as m; '
                     f'print(json.dumps([m.message_definition(m.message_type(t)) '
                     f'for t in {TOPICS!r}]))')


def test_without_ament_prefix_path_the_definitions_are_the_ament_index_ones(monkeypatch):
    env = {k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'}
    done = subprocess.run([sys.executable, '-c', PRINT_DEFINITIONS], env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    without_index = done.stdout.strip()
    # the ament index alone: no Python package location to start from
    monkeypatch.setattr(importlib.util, 'find_spec', lambda name, package=None: None)
    from_index = [messages.message_definition(messages.message_type(t)) for t in TOPICS]
    assert json.loads(without_index) == from_index
    assert 'MSG: std_msgs/Header' in from_index[0]  # nested definitions included


@pytest.mark.parametrize('ament_prefix_path', ['', '/nonexistent'])
def test_a_package_found_nowhere_is_named(monkeypatch, ament_prefix_path):
    monkeypatch.setenv('AMENT_PREFIX_PATH', ament_prefix_path)
    monkeypatch.setattr(importlib.util, 'find_spec', lambda name, package=None: None)
    with pytest.raises(RuntimeError, match=r'^no message definitions of sensor_msgs: .*'
                       f"AMENT_PREFIX_PATH='{ament_prefix_path}'"):
        messages.message_definition(messages.message_type(messages.STATE_TOPIC))


def test_a_state_read_from_its_bytes_is_the_state_rclpy_reads():
    """messages.state_cdr_fields (the recorder reads each state's seal with it) agrees
    with rclpy's deserialisation, and refuses bytes laid out otherwise."""
    from sensor_msgs.msg import JointState

    for topic, command in ((messages.STATE_TOPIC, None), (messages.STATE_TRUE_TOPIC, -1),
                           (messages.STATE_TRUE_TOPIC, 123_456_789)):
        msg = messages.state_to_msg([0.1, -2e-5, 3.0, 4e-4, 20_001.0, -0.5], 5_000_000_007,
                                    -40.0, -41.0, command)
        messages.seal_state(msg, 'run-test', topic)
        fields = messages.state_cdr_fields(messages.serialize(msg))
        assert fields == (5_000_000_007, msg.header.frame_id,
                          [*msg.position, *msg.velocity, *msg.effort])
        assert messages.fields_sealed(fields, 'run-test', topic)
        assert not messages.fields_sealed(fields, 'run-other', topic)
    data = messages.serialize(JointState(name=['a', 'bc'], position=[1.0], effort=[2.0]))
    assert messages.state_cdr_fields(data) == (0, '', [1.0, 2.0])
    assert messages.state_cdr_fields(data[:30]) is None
    assert messages.state_cdr_fields(b'\x00\x00' + data[2:]) is None  # big-endian
