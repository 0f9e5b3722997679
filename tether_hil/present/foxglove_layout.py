"""The Foxglove layout of the rig (``docs/foxglove/tether_hil_layout.json``).

Described with ``foxglove.layouts`` (foxglove-sdk's types for Foxglove layouts, whose panel
configurations are the app's), then written in the form the Foxglove app exports and
imports (*Layouts* > *Import from file*): ``configById`` (one entry per panel, ``Type!id``)
and ``layout``, the tree of binary splits (:func:`app_layout`).

Left: the 3-D panel on ``tether/markers`` (frame ``orbital``, km). Right: four plots of
``tether/view_signals`` (the view node's signals, :data:`tether_rig.messages.VIEW_SIGNALS`):
phi, theta - theta_eq, l - l*, and the tension magnitude -T with the band's limits, and
the phi of every true state (``tether/state_true``, whose ``position`` is (phi, theta, l)
and ``effort`` (0, requested T, applied T), see :mod:`tether_rig.messages`) beside the
view's samples.

``python -m tether_hil.present.foxglove_layout [NAMESPACE]`` prints it (the rig's topics
under ``NAMESPACE``, as ``run --namespace NAME`` names them; default the root);
``test/unit/test_foxglove_layout.py`` holds the committed file to the root's.
"""
from __future__ import annotations

import json

import foxglove.layouts as fl

from tether_hil.present.scene import FRAME_ID
from tether_rig import messages
from tether_rig.sections import fully_qualified

LAYOUT_FILE = 'docs/foxglove/tether_hil_layout.json'  # relative to the repository


def signal_path(name: str) -> str:
    """The message path of one of ``VIEW_SIGNALS``, relative (:func:`layout` puts it under
    the namespace)."""
    return f'{messages.VIEW_SIGNALS_TOPIC}.position[{messages.VIEW_SIGNALS.index(name)}]'


def state_path(field: str, index: int) -> str:
    return f'{messages.STATE_TRUE_TOPIC}.{field}[{index}]'


APP_PANEL_TYPES = {'ThreeDee': '3D', 'Plot': 'Plot'}  # SDK panel type -> the app's
# (id, title, [(path, label, colour, dashed)]): angles in rad, lengths in m, tensions in N
PLOTS = (
    ('phi', 'phi [rad]', [
        (signal_path('phi'), 'phi (view)', '#4e98e2', False),
        (state_path('position', 0), 'phi (every state)', '#9ecbf5', False)]),
    ('theta', 'theta - theta_eq [rad]', [
        (signal_path('theta_offset'), 'theta~ (view)', '#4ec27a', False)]),
    ('length', 'l - l* [m]', [(signal_path('length_error'), 'l - l*', '#e2b84e', False)]),
    ('tension', 'tension -T [N] against the band', [
        (signal_path('tension'), '-T applied (view)', '#e2734e', False),
        (signal_path('tension_min'), 'tension_min', '#d33', True),
        (signal_path('tension_max'), 'tension_max', '#d33', True)]),
)


def plot(title: str, series, namespace: str) -> fl.PlotPanel:
    """A plot against the states' simulation time (their header stamps)."""
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=fully_qualified(path, namespace), label=label, color=colour,
                             enabled=True,
                             timestamp_method='headerStamp',
                             line_style='dashed' if dashed else 'solid')
               for path, label, colour, dashed in series],
        show_legend=True, legend_display='top', x_axis_val='timestamp'))


def layout(namespace: str = '/') -> fl.Layout:
    scene = fl.ThreeDeePanel(title='tether_hil: orbital frame [km]', config=fl.ThreeDeeConfig(
        follow_tf=FRAME_ID, fixed_frame=FRAME_ID,
        topics={fully_qualified(messages.MARKERS_TOPIC, namespace):
                fl.BaseRendererRosMarkerTopicSettings(
            visible=True)},
        camera_state=fl.ThreeDeeCameraState(distance=60.0, perspective=True, phi=60.0,
                                            theta_offset=45.0, target=(10.0, 0.0, 0.0))))
    plots = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=plot(title, series, namespace)) for _, title, series in PLOTS])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=1.2, content=scene), fl.SplitItem(content=plots)]))


def app_layout(content: dict, ids: list[str]) -> dict:
    """The app's form of an SDK layout's ``content``: panels become ``configById`` entries
    named ``Type!id`` (``ids`` in the order the panels come), their titles
    ``foxglovePanelTitle``; a split of n items becomes nested binary splits."""
    config_by_id: dict[str, dict] = {}
    pending = list(ids)

    def tree(node: dict):
        if node['type'] == 'panel':
            name = f'{APP_PANEL_TYPES[node["panelType"]]}!{pending.pop(0)}'
            config_by_id[name] = dict(node.get('config', {}))
            if node.get('title'):
                config_by_id[name]['foxglovePanelTitle'] = node['title']
            return name
        return split(node['items'], node['direction'])

    def split(items: list, direction: str):
        if len(items) == 1:
            return tree(items[0]['content'])
        total = sum(item.get('proportion', 1) for item in items)
        return {'first': tree(items[0]['content']), 'second': split(items[1:], direction),
                'direction': direction,
                'splitPercentage': round(100.0 * items[0].get('proportion', 1) / total, 3)}

    tree_root = tree(content)
    return {'configById': config_by_id, 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1.0}, 'layout': tree_root}


def layout_json(namespace: str = '/') -> str:
    """The layout as the committed file holds it (indented, sorted keys, final newline)."""
    sdk = json.loads(layout(namespace).to_json())
    ids = ['tether'] + [plot_id for plot_id, _, _ in PLOTS]
    return json.dumps(app_layout(sdk['content'], ids), indent=2, sort_keys=True) + '\n'


if __name__ == '__main__':
    import sys
    print(layout_json(sys.argv[1] if len(sys.argv) > 1 else '/'), end='')
