"""``tether-hil run --recording``: what each way of recording starts and sets."""
from __future__ import annotations

from pathlib import Path

import pytest

from tether_hil.cli import main
from tether_hil.rig import run
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'


def test_the_recorder_node_is_the_default_three_processes():
    assert [name for name, _ in run.RECORDINGS['node']] == ['recorder', 'controller', 'plant']
    overrides = run.node_overrides(Path('b'), 10)
    assert overrides[PLANT_NODE]['wait_for_subscribers'] == 2  # controller and recorder
    assert overrides[PLANT_NODE]['wait_for_nodes'] == [RECORDER_NODE]  # by name: volatile states
    assert overrides[RECORDER_NODE]['use_sim_time'] is True


def test_in_process_recording_is_two_processes_the_plant_hosting_the_recorder():
    assert run.RECORDINGS[run.IN_PROCESS] == (('controller', 'tether_controller.node'),
                                              ('plant', 'tether_hil.rig.inprocess'))
    overrides = run.node_overrides(Path('b'), 10, recording=run.IN_PROCESS)
    assert overrides[PLANT_NODE]['wait_for_subscribers'] == 1  # the controller alone
    assert 'wait_for_nodes' not in overrides[PLANT_NODE]  # the recorder taps the plant
    assert overrides[RECORDER_NODE] == {'use_sim_time': False, 'bag_path': 'b',
                                        'overwrite': False,
                                        'discard_partial': False}
    assert overrides[CONTROLLER_NODE]['use_sim_time'] is True


def test_an_unknown_recording_is_refused_before_anything_starts(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(['run', '--params-file', str(CONFIG), '--bag', str(tmp_path / 'b'),
              '--recording', 'thread'])
    assert stop.value.code == 2
    assert "invalid choice: 'thread'" in capsys.readouterr().err
    assert not (tmp_path / 'b').exists()


def test_the_option_offers_every_way_of_recording():
    import argparse

    from tether_hil.commands import run as command
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    (option,) = [a for a in parser._actions if a.dest == 'recording']
    assert tuple(option.choices) == tuple(run.RECORDINGS)
    assert option.default == 'node'
