"""Fixtures for tests with real nodes over DDS: an in-process driver node and params files.

Every wait is bounded by a wall-clock deadline and fails the test with what it waited for.
"""
from __future__ import annotations

import copy
import hashlib
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from sensor_msgs.msg import JointState

from tether_rig import messages, pairing

RIG_PARAMS = Path(__file__).with_name('rig.yaml')
START_TIMEOUT_S = 30.0  # a node process: Python start-up, imports, derivation, discovery


class Driver:
    """A test-side node with bounded spinning and the rig's topics at hand."""

    def __init__(self, node: Node, executor: SingleThreadedExecutor) -> None:
        self.node = node
        self.executor = executor
        self.diagnostics: list[tuple[str, int, str, dict[str, str]]] = []
        self.instance = pairing.new_instance()
        node.create_subscription(DiagnosticArray, messages.DIAGNOSTICS_TOPIC,
                                 lambda m: self.diagnostics.extend(
                                     messages.diagnostics_values(m)), 100)

    def spin_until(self, done: Callable[[], Any], timeout: float, what: str) -> Any:
        """Spin until ``done()`` is truthy and return it; fail after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while True:
            result = done()
            if result:
                return result
            if time.monotonic() > deadline:
                pytest.fail(f'timed out after {timeout:g} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def command(self, tension: float, stamp_ns: int, token: str = '') -> JointState:
        """A command sealed as the rig's controller seals it (:mod:`tether_rig.pairing`),
        with the ``pairing_token`` of the plant (rig.yaml sets none), so the plant obeys
        this driver as its controller."""
        return messages.command_to_msg(tension, stamp_ns, pairing.seal(
            token, self.instance, stamp_ns, tension))

    def publisher(self, topic: str, msg_type=JointState):
        return self.node.create_publisher(msg_type, topic, messages.rig_qos())

    def subscribe(self, topic: str, callback: Callable, msg_type=JointState):
        return self.node.create_subscription(msg_type, topic, callback,
                                             messages.rig_qos(publisher=False))

    def wait_matched(self, pub, timeout: float = START_TIMEOUT_S, count: int = 1) -> None:
        self.spin_until(lambda: pub.get_subscription_count() >= count, timeout,
                        f'{count} subscriber(s) on {pub.topic_name}')

    def status(self, name: str, check: Callable[[int, str, dict], bool], timeout: float,
               what: str) -> tuple[int, str, dict[str, str]]:
        """(level, message, values) of the first ``name`` status with ``check`` true.

        Searches everything received so far, then spins; clear ``diagnostics`` to look only
        at what comes next.
        """
        def found():
            for entry in self.diagnostics:
                if entry[0] == name and check(*entry[1:]):
                    return entry[1:]
            return None
        return self.spin_until(found, timeout, f'{name} diagnostics with {what}')

    def get_parameters(self, node: str, names: list[str], timeout: float = START_TIMEOUT_S
                       ) -> dict[str, Any]:
        """GetParameters of ``names`` on ``node`` (a name, or a full one: ``/sat1/...``),
        as plain values."""
        client = self.node.create_client(GetParameters, f'/{node.lstrip("/")}/get_parameters')
        try:
            self.spin_until(client.service_is_ready, timeout, f'{node}/get_parameters')
            future = client.call_async(GetParameters.Request(names=names))
            self.spin_until(future.done, timeout, f'the {node} get_parameters reply')
            return dict(zip(names, (parameter_value_to_python(v)
                                    for v in future.result().values)))
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node_name: str, params: list[Parameter],
                       timeout: float = START_TIMEOUT_S):
        """SetParameters on ``node_name``; the list of SetParametersResult."""
        client = self.node.create_client(SetParameters, f'/{node_name}/set_parameters')
        try:
            self.spin_until(client.service_is_ready, timeout,
                            f'the {node_name} set_parameters service')
            future = client.call_async(SetParameters.Request(
                parameters=[p.to_parameter_msg() for p in params]))
            self.spin_until(future.done, timeout, f'the {node_name} set_parameters reply')
            return future.result().results
        finally:
            self.node.destroy_client(client)


@pytest.fixture
def driver() -> Iterator[Driver]:
    """A node on its own rclpy context in the test process, torn down after the test."""
    context = Context()
    rclpy.init(context=context)
    node = Node(f'test_driver_{uuid.uuid4().hex[:8]}', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield Driver(node, executor)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


@pytest.fixture
def params_file(tmp_path: Path) -> Callable[..., Path]:
    """``params_file(shared={...}, plant={...}, controller={...})``: rig.yaml with overrides.

    A value of None deletes the key.
    """
    base = yaml.safe_load(RIG_PARAMS.read_text())
    count = [0]

    def write(shared: Optional[dict] = None, plant: Optional[dict] = None,
              controller: Optional[dict] = None) -> Path:
        doc = copy.deepcopy(base)
        for section, extra in (('/**', shared), ('/**/tether_plant', plant),
                               ('/**/tether_controller', controller)):
            values = doc.setdefault(section, {'ros__parameters': {}})['ros__parameters']
            for key, value in (extra or {}).items():
                if value is None:
                    values.pop(key, None)
                else:
                    values[key] = value
        count[0] += 1
        path = tmp_path / f'params-{count[0]}.yaml'
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return path
    return write


def digest(directory: Path) -> str:
    """SHA-256 over the names and bytes of the files in ``directory``: unchanged or not."""
    h = hashlib.sha256()
    for path in sorted(directory.iterdir()):
        h.update(path.name.encode() + b'\0' + path.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope='session')
def folder_digest() -> Callable[[Path], str]:
    """:func:`digest`, for tests that check that a bag was left as it was."""
    return digest


@pytest.fixture
def wait_running() -> Callable[[Any, Path, float], None]:
    """``wait(run, bag_dir, timeout_s)``: until the run's bag holds 50 kB (the loop is going);
    fails with the run's output when it stops first or ``timeout_s`` passes."""
    def wait(run, bag_dir: Path, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        mcap = bag_dir / 'bag_0.mcap'
        while not (mcap.exists() and mcap.stat().st_size > 50_000):
            if time.monotonic() > deadline or not run.running():
                pytest.fail(f'the run did not get going:\n{run.output()}')
            time.sleep(0.05)
    return wait
