"""``messages.message_definition`` needs no ament index (the README's colcon recipe)."""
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
