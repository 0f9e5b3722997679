"""The committed Foxglove layout is what tether_hil.present.foxglove_layout builds, and every path
in it names a rig topic and an element the message has."""
import json
import re
from pathlib import Path

from tether_hil.present.foxglove_layout import LAYOUT_FILE, layout_json
from tether_hil.present.scene import FRAME_ID
from tether_rig import messages

ROOT = Path(__file__).resolve().parents[2]
PATH = re.compile(r'^/(?P<topic>[\w/]+)\.(?P<field>position|velocity|effort)\[(?P<i>\d)\]$')


def leaves(node):
    """The panel ids of the layout tree, in order."""
    if isinstance(node, str):
        yield node
    else:
        assert node['direction'] in ('row', 'column') and 0 < node['splitPercentage'] < 100
        yield from leaves(node['first'])
        yield from leaves(node['second'])


def test_committed_layout_is_the_generated_one():
    assert (ROOT / LAYOUT_FILE).read_text() == layout_json()


def test_layout_shows_the_markers_and_plots_the_view_signals():
    app = json.loads(layout_json())
    ids = list(leaves(app['layout']))
    assert sorted(ids) == sorted(app['configById'])  # every panel placed once
    scenes = [app['configById'][i] for i in ids if i.startswith('3D!')]
    plots = [app['configById'][i] for i in ids if i.startswith('Plot!')]
    assert len(scenes) == 1 and len(plots) == 4 and ids[0].startswith('3D!')
    assert set(scenes[0]['topics']) == {'/' + messages.MARKERS_TOPIC}
    assert scenes[0]['fixedFrame'] == FRAME_ID
    plotted = set()
    for plot in plots:
        assert plot['foxglovePanelTitle']
        for series in plot['paths']:
            assert series['enabled'] is True and series['timestampMethod'] == 'headerStamp'

            match = PATH.match(series['value'])
            assert match, series['value']
            topic, index = match['topic'], int(match['i'])
            assert messages.message_type(topic) is not None
            if topic == messages.VIEW_SIGNALS_TOPIC:
                assert match['field'] == 'position'
                plotted.add(messages.VIEW_SIGNALS[index])
            else:
                assert topic == messages.STATE_TRUE_TOPIC and index < 3
    assert plotted == set(messages.VIEW_SIGNALS)  # phi, theta~, l - l*, -T and the band


def test_a_namespaced_layout_names_the_topics_under_the_namespace():
    """``python -m tether_hil.present.foxglove_layout sat1``: a rig run with ``--namespace
    sat1`` publishes ``/sat1/tether/markers`` and the rest."""
    root, sat1 = layout_json(), layout_json('sat1')
    assert layout_json('/sat1') == sat1 != root
    assert sat1 == root.replace('"/tether/', '"/sat1/tether/')
