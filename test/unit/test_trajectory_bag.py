"""``simulate --bag DIR --view``: the offline bag holds the view node's topics, one view
per stride of states, each the scene of its state, and still passes every check."""
from pathlib import Path

import numpy as np
import pytest

from tether_hil.analysis.replay.checks import check_bag
from tether_hil.analysis.replay.record import load_run
from tether_hil.bag import read_bag
from tether_hil.cli import main
from tether_hil.present.scene import FRAME_ID, M_PER_KM, subsatellite_position
from tether_hil.present.trajectory_bag import view_stride
from tether_rig import messages

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
MARKERS, SIGNALS = '/' + messages.MARKERS_TOPIC, '/' + messages.VIEW_SIGNALS_TOPIC


def test_view_stride_keeps_at_most_the_limit():
    assert view_stride(10, 2000) == 1
    assert view_stride(10_862, 2000) == 6
    assert len(range(0, 10_862, view_stride(10_862, 2000))) <= 2000


def test_an_offline_bag_with_the_view_passes_bag_check(tmp_path, capsys):
    bag_dir = tmp_path / 'sim'
    assert main(['simulate', '--params-file', str(CONFIG), '--orbits', '0.1',
                 '--bag', str(bag_dir), '--view']) == 0
    recorded = read_bag(bag_dir)
    run = load_run(bag_dir)
    markers, signals = recorded.on(MARKERS), recorded.on(SIGNALS)
    assert len(markers) == len(signals) == len(run.truth)  # 109 states: a view each
    by_stamp = dict(zip(run.state_stamps_ns.tolist(), run.truth))
    for m, s in zip(markers, signals):
        stamp, frame, shapes = messages.msg_to_shapes(messages.deserialize(m.data, MARKERS))
        assert frame == FRAME_ID and m.log_time_ns == stamp
        sub = {(x.ns, x.id): x for x in shapes}[('subsatellite', 0)].points[0]
        np.testing.assert_allclose(sub * M_PER_KM, subsatellite_position(by_stamp[stamp]),
                                   rtol=1e-12)
        signal_stamp, values = messages.msg_to_view_signals(
            messages.deserialize(s.data, SIGNALS))
        assert signal_stamp == stamp
        assert values[0] == by_stamp[stamp][0]  # phi
    report = check_bag(bag_dir)
    assert report.ok, [f.line() for f in report.findings]


def test_view_without_a_bag_is_refused(capsys):
    assert main(['simulate', '--params-file', str(CONFIG), '--orbits', '0.1', '--view']) == 2
    assert 'needs --bag' in capsys.readouterr().err


@pytest.mark.parametrize('section', ['view_rate: 0.0', 'trail_points: -1'])
def test_a_bad_view_section_is_refused_before_anything_is_written(tmp_path, capsys, section):
    params = tmp_path / 'p.yaml'
    params.write_text(CONFIG.read_text() + f'\ntether_view:\n  ros__parameters:\n    {section}\n')
    assert main(['simulate', '--params-file', str(params), '--orbits', '0.1',
                 '--bag', str(tmp_path / 'b'), '--view']) == 2
    assert section.split(':')[0] in capsys.readouterr().err
    assert not (tmp_path / 'b').exists()
