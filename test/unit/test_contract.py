"""docs/contract.md held to the code: the seal's worked example, the shared parameters, the
QoS depth, the timing constants it states."""
import re
import struct
from pathlib import Path

from tether_rig import pairing
from tether_rig.messages import RIG_QOS_DEPTH
from tether_rig.params import SHARED_PARAMS, coerce, scalar_value
from tether_sim import command_policy
from tether_sim.params import PLANT_PARAMS

ROOT = Path(__file__).resolve().parents[2]
CONTRACT = (ROOT / 'docs' / 'contract.md').read_text()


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
