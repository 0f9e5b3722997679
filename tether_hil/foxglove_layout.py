"""The Foxglove layout of the rig (``docs/foxglove/tether_hil_layout.json``), built with
``foxglove.layouts`` (foxglove-sdk), the SDK's types for Foxglove layouts.

Left: the 3-D panel on ``tether/markers`` (frame ``orbital``, km). Right: four plots of
``tether/view_signals`` (the view node's signals, :data:`tether_rig.messages.VIEW_SIGNALS`):
phi, theta - theta_eq, l - l*, and the tension magnitude -T with the band's limits, and
the phi of every true state (``tether/state_true``, whose ``position`` is (phi, theta, l)
and ``effort`` (0, requested T, applied T), see :mod:`tether_rig.messages`) beside the
view's samples.

``python -m tether_hil.foxglove_layout`` prints it; ``test/unit/test_foxglove_layout.py``
holds the committed file to this output.
"""
from __future__ import annotations

import json

import foxglove.layouts as fl

from tether_hil.scene import FRAME_ID
from tether_rig import messages

LAYOUT_FILE = 'docs/foxglove/tether_hil_layout.json'  # relative to the repository


def signal_path(name: str) -> str:
    """The message path of one of ``VIEW_SIGNALS``."""
    return f'/{messages.VIEW_SIGNALS_TOPIC}.position[{messages.VIEW_SIGNALS.index(name)}]'


def state_path(field: str, index: int) -> str:
    return f'/{messages.STATE_TRUE_TOPIC}.{field}[{index}]'


# (title, [(path, label, colour, dashed)]): angles in rad, lengths in m, tensions in N
PLOTS = (
    ('phi [rad]', [(signal_path('phi'), 'phi (view)', '#4e98e2', False),
                   (state_path('position', 0), 'phi (every state)', '#9ecbf5', False)]),
    ('theta - theta_eq [rad]', [(signal_path('theta_offset'), 'theta~ (view)', '#4ec27a',
                                 False)]),
    ('l - l* [m]', [(signal_path('length_error'), 'l - l*', '#e2b84e', False)]),
    ('tension -T [N] against the band', [
        (signal_path('tension'), '-T applied (view)', '#e2734e', False),
        (signal_path('tension_min'), 'tension_min', '#d33', True),
        (signal_path('tension_max'), 'tension_max', '#d33', True)]),
)


def plot(title: str, series) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=path, label=label, color=colour,
                             line_style='dashed' if dashed else 'solid')
               for path, label, colour, dashed in series],
        show_legend=True, legend_display='top', x_axis_val='timestamp'))


def layout() -> fl.Layout:
    scene = fl.ThreeDeePanel(title='tether_hil: orbital frame [km]', config=fl.ThreeDeeConfig(
        follow_tf=FRAME_ID, fixed_frame=FRAME_ID,
        topics={f'/{messages.MARKERS_TOPIC}': fl.BaseRendererRosMarkerTopicSettings(
            visible=True)},
        camera_state=fl.ThreeDeeCameraState(distance=60.0, perspective=True, phi=60.0,
                                            theta_offset=45.0, target=(10.0, 0.0, 0.0))))
    plots = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=plot(title, series)) for title, series in PLOTS])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=1.2, content=scene), fl.SplitItem(content=plots)]))


def layout_json() -> str:
    """The layout as the committed file holds it (indented, sorted keys, final newline)."""
    return json.dumps(json.loads(layout().to_json()), indent=2, sort_keys=True) + '\n'


if __name__ == '__main__':
    print(layout_json(), end='')
