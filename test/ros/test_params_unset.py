"""``ros2 param load`` of a dump: a NOT_SET value means "unset" (issue 11, item 3).

``ros2 param dump`` writes a declared but unset parameter as ``null``; ``ros2 param load``
sends it back through SetParameters as PARAMETER_NOT_SET. The plant and the controller
accept it as unset (the default; None for an optional parameter), and the parameter stays
declared, so that it can be set again. (A ``null`` in ``--params-file``:
``test_params_agree.py``.)
"""
from __future__ import annotations

import pytest
import yaml
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file, parameter_value_to_python

TIMEOUT_S = 30.0


def unset(name: str) -> Parameter:
    return Parameter(name, Parameter.Type.NOT_SET)


def call(driver, node: str, srv, service: str, request):
    client = driver.node.create_client(srv, f'/{node}/{service}')
    try:
        driver.spin_until(client.service_is_ready, TIMEOUT_S, f'{node} {srv.__name__}')
        future = client.call_async(request)
        driver.spin_until(future.done, TIMEOUT_S, f'the {node} {srv.__name__} reply')
        return future.result()
    finally:
        driver.node.destroy_client(client)


def values(driver, node: str, names: list[str]) -> dict:
    reply = call(driver, node, GetParameters, 'get_parameters',
                 GetParameters.Request(names=names))
    return dict(zip(names, (parameter_value_to_python(v) for v in reply.values)))


def declared(driver, node: str) -> set[str]:
    return set(call(driver, node, ListParameters, 'list_parameters',
                    ListParameters.Request()).result.names)


def test_controller_takes_not_set_as_unset_and_keeps_the_parameter(driver, start_node,
                                                                   params_file):
    controller = start_node('controller', params_file(controller={'m_bar': 2.0}))
    results = driver.set_parameters('tether_controller', [unset('closed_loop_poles'),
                                                          unset('k1'), unset('m_bar')])
    assert all(r.successful for r in results), [r.reason for r in results]
    assert {'closed_loop_poles', 'k1', 'm_bar'} <= declared(driver, 'tether_controller')
    assert values(driver, 'tether_controller', ['closed_loop_poles', 'm_bar']) == {
        'closed_loop_poles': None, 'm_bar': None}
    (again,) = driver.set_parameters('tether_controller', [
        Parameter('closed_loop_poles', value=[-1.0, -2.0, -3.0, -4.0])])
    assert again.successful, again.reason
    assert values(driver, 'tether_controller', ['closed_loop_poles']) == {
        'closed_loop_poles': [-1.0, -2.0, -3.0, -4.0]}
    assert controller.running(), controller.output()


def test_plant_takes_not_set_as_unset_and_keeps_the_parameter(driver, start_node, params_file):
    plant = start_node('plant', params_file())
    results = driver.set_parameters('tether_plant', [unset('scheduled_faults'),
                                                     unset('command_timeout')])
    assert all(r.successful for r in results), [r.reason for r in results]
    assert {'scheduled_faults', 'command_timeout'} <= declared(driver, 'tether_plant')
    (again,) = driver.set_parameters('tether_plant', [Parameter('command_timeout', value=5.0)])
    assert again.successful, again.reason
    assert values(driver, 'tether_plant', ['command_timeout']) == {'command_timeout': 5.0}
    # unset is the default: a frozen parameter set back to its default is no change
    (frozen,) = driver.set_parameters('tether_plant', [unset('mode')])
    assert frozen.successful, frozen.reason
    assert plant.running(), plant.output()


@pytest.mark.parametrize('role', ['controller', 'plant'])
def test_a_param_dump_loads_back_through_ros2_param_load(
        driver, start_node, params_file, tmp_path, role):
    """``ros2 param dump`` then ``ros2 param load``: the loader (rclpy's
    ``parameter_dict_from_yaml_file``) sends each ``null`` as the string ``'None'``, which
    failed 14 times ("k1 = 'None': must be a number")."""
    node = f'tether_{role}'
    start_node(role, params_file())
    names = sorted(call(driver, node, ListParameters, 'list_parameters',
                        ListParameters.Request()).result.names)
    dumped = values(driver, node, names)
    assert any(v is None for v in dumped.values())  # optional parameters dump as null
    dump = tmp_path / 'dump.yaml'
    dump.write_text(yaml.safe_dump({f'/{node}': {'ros__parameters': dumped}}))  # ros2 param dump
    loaded = parameter_dict_from_yaml_file(str(dump), target_nodes=[f'/{node}'])
    assert set(loaded) == set(names)
    results = driver.set_parameters(node, [Parameter.from_parameter_msg(m)
                                           for m in loaded.values()])
    failed = [(name, r.reason) for name, r in zip(loaded, results) if not r.successful]
    # rclpy's own read-only parameter fails ros2 param load of any node's dump alike
    assert failed == [('start_type_description_service', 'Trying to set a read-only '
                       'parameter: start_type_description_service.')]
    again = values(driver, node, names)  # unset stays unset: the defaults, as dumped
    assert {n for n, v in again.items() if v in (None, 'None')} == {
        n for n, v in dumped.items() if v is None}
