"""Run-time parameter sets are checked in on_set and applied in post_set
(:meth:`tether_rig.runtime.RigNode.check_then_apply`): the plant and the controller, built
in the test process and set directly."""
from __future__ import annotations

from typing import Any, Callable, Iterator

import pytest
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from tether_controller.law import derive
from tether_controller.node import ControllerNode
from tether_sim.node import PlantNode

BAD_POLES = [-1.0, -1.5, -2.0, 0.5]
NEW_POLES = [-2.0, -2.5, -3.0, -3.5]
# node, what it applies, (a set its check refuses, a set it accepts), the name set
CASES = {
    'controller': (ControllerNode, lambda n: n.law, 'closed_loop_poles', BAD_POLES, NEW_POLES),
    'plant': (PlantNode, lambda n: n.config, 'command_timeout', -1.0, 3.0),
}


@pytest.fixture(params=list(CASES))
def case(request) -> Iterator[tuple[Any, Callable[[Any], Any], str, Any, Any]]:
    make, applied, name, bad, good = CASES[request.param]
    rclpy.init(args=[])
    node = make()
    try:
        yield node, applied, name, bad, good
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_a_set_the_check_refuses_changes_nothing(case):
    node, applied, name, bad, _ = case
    before, value = applied(node), node.get_parameter(name).value
    result = node.set_parameters_atomically([Parameter(name, value=bad)])
    assert not result.successful and name in result.reason
    assert applied(node) is before
    assert node.get_parameter(name).value == value


def test_a_set_refused_after_the_check_changes_nothing(case):
    """Another on_set callback, called after the node's check, refuses the set: the node
    applies nothing (an on_set that applied would already have changed it)."""
    node, applied, name, _, good = case
    node._on_set_parameters_callbacks.append(  # rclpy calls this list in order
        lambda params: SetParametersResult(successful=False, reason='refused later'))
    before, value = applied(node), node.get_parameter(name).value
    result = node.set_parameters_atomically([Parameter(name, value=good)])
    assert not result.successful and result.reason == 'refused later'
    assert applied(node) is before
    assert node.get_parameter(name).value == value
    node._on_set_parameters_callbacks.pop()
    assert node.set_parameters_atomically([Parameter(name, value=good)]).successful
    assert applied(node) is not before  # (nothing pending from the refused set was lost)


def test_the_change_is_applied_after_rclpy_stored_it(case):
    node, applied, name, _, good = case
    before = applied(node)
    seen = []
    node.add_post_set_parameters_callback(  # called before the node's own post_set
        lambda params: seen.append((node.get_parameter(name).value, applied(node) is before)))
    assert node.set_parameters_atomically([Parameter(name, value=good)]).successful
    assert seen == [(good, True)]  # stored, not yet applied
    assert applied(node) is not before
    if isinstance(node, ControllerNode):
        assert node.law.gains == derive(node.law.config).gains
        assert list(node.law.config.closed_loop_poles) == NEW_POLES
    else:
        assert node.config.command_timeout == good
