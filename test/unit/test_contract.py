"""docs/contract.md held to the code: the seals' worked examples, the shared parameters, the
QoS depth, the timing constants it states."""
import importlib.util
import re
import struct
from pathlib import Path
from types import SimpleNamespace

from tether_rig import messages, pairing
from tether_rig.messages import RIG_QOS_DEPTH
from tether_rig.params import SHARED_PARAMS, coerce, scalar_value
from tether_sim import command_policy
from tether_sim.params import PLANT_PARAMS

ROOT = Path(__file__).resolve().parents[2]
CONTRACT = (ROOT / 'docs' / 'contract.md').read_text()
EXAMPLE = ROOT / 'examples' / 'external_controller.py'


def worked_example() -> dict[str, str]:
    """The key: value lines of the fenced block after 'Worked example'."""
    block = CONTRACT.split('Worked example', 1)[1].split('```text\n', 1)[1].split('```', 1)[0]
    return dict(line.split(':', 1) for line in block.strip().splitlines())


def test_the_worked_example_is_the_seal_the_plant_verifies():
    ex = {k.strip(): v.strip() for k, v in worked_example().items()}
    stamp, tension = int(ex['stamp_ns']), float(ex['tension'])
    payload = (ex['instance'].encode() + b'|' + struct.pack('<q', stamp)
               + struct.pack('<d', tension))
    assert payload.hex() == ex['payload']  # the byte layout as written
    assert pairing.seal(ex['token'], ex['instance'], stamp, tension) == ex['frame_id']
    assert pairing.sealed_by(ex['token'], ex['frame_id'], stamp, tension) == ex['instance']
    assert len(ex['instance']) == pairing.INSTANCE_CHARS
    assert len(ex['frame_id'].split(':')[1]) == pairing.MAC_HEX


def test_the_python_snippet_computes_the_example():
    snippet = CONTRACT.split('In Python:', 1)[1].split('```python\n', 1)[1].split('```', 1)[0]
    ex = {k.strip(): v.strip() for k, v in worked_example().items()}
    scope = {'token': ex['token'], 'instance': ex['instance'],
             'stamp_ns': int(ex['stamp_ns']), 'tension': float(ex['tension'])}
    exec(snippet, scope)  # noqa: S102 (the document's own code)
    assert scope['frame_id'] == ex['frame_id']


def test_the_shared_parameter_table_is_the_code_s():
    section = CONTRACT.split('## 7.', 1)[1].split('## 8.', 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        name = re.fullmatch(r'`(\w+)`', cells[0]) if cells else None
        if name and len(cells) == 4:
            rows[name.group(1)] = (cells[1], cells[2].strip('`'))
    assert set(rows) == {s.name for s in SHARED_PARAMS}
    for spec in SHARED_PARAMS:
        kind, default = rows[spec.name]
        assert kind == spec.kind, spec.name
        text = "''" if default == "''" else default
        value = '' if text == "''" else coerce(spec, scalar_value(text, quoted=False))
        assert value == spec.default, spec.name


def test_the_stated_qos_and_timing_are_the_code_s():
    assert f'keep-last {RIG_QOS_DEPTH}' in CONTRACT
    assert f'{command_policy.REPAIR_AFTER_S:g} s of wall time' in CONTRACT
    defaults = {s.name: s.default for s in PLANT_PARAMS}
    assert f'default {defaults["lockstep_timeout"]:g}; 0 waits forever' in CONTRACT
    assert f'[s of simulation time, default {defaults["command_timeout"]:g}]' in CONTRACT
    assert '`command_seal` (`required` or `off`)' in CONTRACT
    assert defaults['command_seal'] == 'required'


def state_example() -> dict[str, str]:
    """The key: value lines of the fenced block after 'Worked example of a state'."""
    block = CONTRACT.split('Worked example of a state', 1)[1].split('```text\n', 1)[1]
    lines = block.split('```', 1)[0].strip().splitlines()
    return {k.strip(): v.strip() for k, v in (line.split(':', 1) for line in lines)}


def example_values(ex: dict[str, str]) -> list[float]:
    return [float(v) for field in ('position', 'velocity', 'effort') for v in ex[field].split()]


def test_the_state_example_is_the_seal_the_plant_writes():
    ex = state_example()
    stamp, values = int(ex['stamp_ns']), example_values(ex)
    payload = (ex['kind'].encode() + b'||' + struct.pack('<q', stamp)
               + struct.pack('<9d', *values))
    assert payload.hex() == ex['payload']  # the byte layout as written
    msg = messages.state_to_msg([values[0], values[3], values[1], values[4], values[2],
                                 values[5]], stamp, values[8])
    messages.seal_state(msg, ex['token'], messages.STATE_TOPIC)
    assert msg.header.frame_id == ex['frame_id']
    assert messages.state_sealed(msg, ex['token'], '/' + messages.STATE_TOPIC)
    assert not messages.state_sealed(msg, ex['token'], messages.STATE_TRUE_TOPIC)
    assert not messages.state_sealed(msg, 'run-another', messages.STATE_TOPIC)


def test_the_python_snippet_verifies_the_state_example():
    snippet = CONTRACT.split('Worked example of a state', 1)[1].split('```python\n', 1)[1]
    ex = state_example()
    values = example_values(ex)
    msg = SimpleNamespace(header=SimpleNamespace(
        frame_id=ex['frame_id'], stamp=SimpleNamespace(sec=int(ex['stamp_ns']) // 10**9,
                                                       nanosec=int(ex['stamp_ns']) % 10**9)),
        position=values[:3], velocity=values[3:6], effort=values[6:])
    for frame_id, sealed in ((ex['frame_id'], True), (':' + '0' * 16, False), ('', False)):
        msg.header.frame_id = frame_id
        scope = {'token': ex['token'], 'msg': msg}
        exec(snippet.split('```', 1)[0], scope)  # noqa: S102 (the document's own code)
        assert scope['sealed'] is sealed, frame_id


def test_the_example_controller_verifies_the_state_seal():
    """examples/external_controller.py answers the plant's sealed states only."""
    spec = importlib.util.spec_from_file_location('external_controller', EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    ex = state_example()
    values = example_values(ex)
    msg = messages.state_to_msg([values[0], values[3], values[1], values[4], values[2],
                                 values[5]], int(ex['stamp_ns']), values[8])
    messages.seal_state(msg, ex['token'], messages.STATE_TOPIC)
    assert example.state_sealed(ex['token'], msg)
    assert not example.state_sealed('run-another', msg)
    msg.position[2] += 1.0  # a copied seal on other values
    assert not example.state_sealed(ex['token'], msg)
    msg.header.frame_id = ''
    assert not example.state_sealed(ex['token'], msg)
