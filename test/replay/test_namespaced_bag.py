"""A bag recorded in a namespace (``run --namespace sat1``: ``/sat1/tether/state``,
``/sat1/clock``, ...): ``bag check`` and ``bag info`` find the rig's topics under it."""
from __future__ import annotations

import json

from tether_hil import bag

from bag_tools import make_short_bag, run_tool


def namespaced(src, dst, namespace: str = '/sat1'):
    """``src`` with every topic moved under ``namespace``, as its recorder would name them."""
    original = bag.read_bag(src)
    topics = [bag.TopicSpec(namespace + t.name, t.type_name, t.definition, t.qos_yaml,
                            t.type_hash) for t in original.topics.values()]
    metadata = {k: v for k, v in original.metadata.items() if k not in bag.WRITER_RECORDS}
    with bag.BagWriter(dst, topics, metadata=metadata) as writer:
        for m in original.messages:
            writer.write(namespace + m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    return dst


def test_bag_check_and_info_read_a_namespaced_bag_as_the_root_one(capsys, tmp_path):
    root = make_short_bag(tmp_path / 'root')
    capsys.readouterr()
    sat1 = namespaced(root, tmp_path / 'sat1')
    code, root_lines, _ = run_tool(capsys, 'bag', 'check', str(root))
    assert code == 0
    code, sat1_lines, err = run_tool(capsys, 'bag', 'check', str(sat1))
    assert code == 0, sat1_lines + err
    assert sat1_lines == root_lines  # the same findings, the same counts
    code, out, _ = run_tool(capsys, 'bag', 'info', '--json', str(sat1))
    result = json.loads(out)
    assert result['namespace'] == '/sat1'
    assert '/sat1/tether/state' in result['topics']
    code, out, _ = run_tool(capsys, 'bag', 'info', '--json', str(root))
    assert json.loads(out)['namespace'] == '/'


def test_the_runs_progress_follows_the_namespaced_state_topic(capsys, tmp_path):
    """``run --namespace``'s progress (and its stall watch) reads the recorded
    ``/sat1/tether/state``, not ``/tether/state``."""
    from tether_hil.rig.run import RecordedProgress

    root = make_short_bag(tmp_path / 'root')
    (tmp_path / 'sat1').mkdir()
    progress = {ns: RecordedProgress(tmp_path / 'sat1', 5.0, ns) for ns in ('/sat1', '/')}
    namespaced(root, tmp_path / 'sat1')
    assert progress['/sat1'].poll() == 326  # 0.3 orbits of 5 s steps
    assert progress['/'].poll() is None


def test_bag_info_lists_the_run_time_changes_of_a_namespaced_bag(capsys, tmp_path):
    """``bag info --json`` reads ``/sat1/tether/parameter_changes``, as ``bag check`` does
    (it read ``/tether/parameter_changes`` alone: an empty list under a namespace)."""
    from tether_hil.bag.topics import bag_topic
    from tether_rig import changes, messages
    from tether_rig.names import CONTROLLER_NODE, PLANT_NODE

    root = make_short_bag(tmp_path / 'root')
    capsys.readouterr()
    original = bag.read_bag(root)
    token = original.parameters[PLANT_NODE]['pairing_token']
    text = changes.record(CONTROLLER_NODE, 'decay_per_orbit', 40.0, 80.0, 100 * 5 * 10 ** 9,
                          None, 1, token, None)
    spec = bag_topic(messages.PARAMETER_CHANGES_TOPIC, messages.rig_qos())
    with_change = tmp_path / 'with_change'
    metadata = {k: v for k, v in original.metadata.items() if k not in bag.WRITER_RECORDS}
    with bag.BagWriter(with_change, list(original.topics.values()) + [spec],
                       metadata=metadata) as writer:
        for m in original.messages:
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
        writer.write(spec.name, messages.serialize(messages.change_msg(text)), 0, 0)
    sat1 = namespaced(with_change, tmp_path / 'sat1')
    for path, namespace in ((with_change, '/'), (sat1, '/sat1')):
        code, out, _ = run_tool(capsys, 'bag', 'info', '--json', str(path))
        result = json.loads(out)
        assert result['namespace'] == namespace
        assert [(c['node'], c['name'], c['value'], c['step']) for c in
                result['parameter_changes']] == [(CONTROLLER_NODE, 'decay_per_orbit', 80.0, 100)]
