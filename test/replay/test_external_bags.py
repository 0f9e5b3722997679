"""``bag check`` and ``bag report`` of bags driven by an external controller or on the open
bench, made from the committed reference bag by changing what its parameters say."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import load_run
from tether_hil.analysis.report_card import answers, fail_safe_steps, report_card
from tether_hil.cli import main
from tether_rig.errors import ConfigError
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE

BAGS = Path(__file__).resolve().parents[2] / 'bags'


@pytest.fixture(scope='module')
def linear():
    return load_run(BAGS / 'linear')


def as_run(run, drop_controller: bool = False, **plant):
    parameters = {node: dict(values) for node, values in run.parameters.items()}
    parameters[PLANT_NODE] |= plant
    if drop_controller:
        del parameters[CONTROLLER_NODE]
    seal_off = parameters[PLANT_NODE].get('command_seal') == 'off'
    return dataclasses.replace(run, parameters=parameters, seal_off=seal_off,
                               sealed=not seal_off)


def lines(findings) -> dict[str, str]:
    return {f.check: f.line() for f in findings}


def test_an_external_controller_without_a_law_skips_only_the_law_s_checks(linear):
    found = check_run(as_run(linear, drop_controller=True, controller='external'))
    assert all(f.ok for f in found), [f.line() for f in found]
    by = lines(found)
    for check in ('controller replay', 'law record', 'decay'):
        assert by[check].startswith(f'SKIP {check}: not checked: external controller'), by
    for check in ('plant replay', 'command integrity', 'tensions explained', 'continuity',
                  'planned length', 'mode', 'tension limits'):
        assert by[check].startswith(f'PASS {check}:'), by[check]


def test_an_external_controller_declaring_a_rig_law_is_replayed_against_it(linear):
    found = lines(check_run(as_run(linear, controller='external')))
    assert found['controller replay'].startswith('PASS controller replay: 5431 commands')
    other = dict(linear.parameters[CONTROLLER_NODE], law='centre_manifold')
    run = as_run(linear, controller='external')
    run = dataclasses.replace(run, parameters={**run.parameters, CONTROLLER_NODE: other})
    assert lines(check_run(run))['law record'].startswith('FAIL')  # not the law it ran


def test_without_its_controller_s_parameters_a_rig_bag_still_fails(linear):
    found = lines(check_run(as_run(linear, drop_controller=True)))
    assert found['parameters'].startswith('FAIL parameters: the bag records no parameters '
                                          'of tether_controller')


def test_the_open_bench_skips_command_integrity(linear):
    by = lines(check_run(as_run(linear, command_seal='off')))
    assert by['command integrity'] == ('SKIP command integrity: not checked: seal off '
                                       '(command_seal: off, the open bench: commands from '
                                       'any publisher are obeyed and recorded as the '
                                       'controller\'s)')
    assert by['tensions explained'].startswith('PASS')


def test_the_report_card_of_a_reference_bag(capsys):
    card = report_card(BAGS / 'centre_manifold', optimal_orbits=2.0)
    assert card.controller == 'rig' and card.law == 'centre_manifold'
    assert (card.on_time, card.late, card.missing) == (5431, 0, 0)
    assert card.fail_safe_steps == 0 and not any(card.refused.values())
    assert card.saturated_steps == 0 and card.commands_outside_band == 0
    assert card.final_amplitude_deg < card.initial_amplitude_deg == pytest.approx(10.0)
    assert card.orbits_to_1deg is None and card.ratio_to_optimal is None  # 5 orbits: > 1 deg
    assert main(['bag', 'report', str(BAGS / 'centre_manifold'), '--json']) == 0
    assert json.loads(capsys.readouterr().out)['on_time'] == 5431
    assert main(['bag', 'report', str(BAGS / 'linear')]) == 0
    text = capsys.readouterr().out
    assert 'answers: 5431 on time, 0 late, 0 missing' in text and 'orbits to 1 deg' in text
    with pytest.raises(ConfigError, match='--optimal'):
        report_card(BAGS / 'linear', optimal_orbits=0.0)


def test_the_report_card_counts_missing_and_fail_safe_answers(linear):
    keep = np.ones(linear.commands.size, dtype=bool)
    keep[10:20] = False  # ten states left unanswered: the lockstep fail-safe stepped them
    run = dataclasses.replace(linear, command_stamps_ns=linear.command_stamps_ns[keep],
                              commands=linear.commands[keep],
                              command_publish_ns=linear.command_publish_ns[keep])
    on_time, late, missing = answers(run, SimpleNamespace(plant_rate=0.0))
    assert (on_time, late, missing) == (5421, 0, 10)
    assert fail_safe_steps(run, on_time) == 10
    shifted = dataclasses.replace(linear, commands=linear.commands + 1e-3)  # not what the
    assert answers(shifted, SimpleNamespace(plant_rate=0.0))[:2] == (0, 5431)  # plant used
