#!/usr/bin/env python3
"""An external controller for the tether_hil rig, written against docs/contract.md alone.

It imports nothing of tether_hil: rclpy, sensor_msgs and the standard library. Its law is
Rupp's length/length-rate baseline,

    T = -m (u + Omega^2 (a (l - l*) + b v / Omega)),   clamped to [-tension_max, -tension_min]

with Omega = sqrt(mu / r0^3) [rad/s] and u [m/s^2] the nominal acceleration that holds the
equilibrium, both computed here from the shared physics parameters (the ``/**`` section of
the rig's params file). Each state on ``tether/state`` that carries the plant's seal
(docs/contract.md, "The state seal") is answered on ``tether/tension_command`` with the
state's stamp and the command seal of docs/contract.md; any other state (a node publishing
on the state topic) is ignored and counted (``foreign_states``, logged every 2 s).

Run it beside ``tether-hil run --controller external`` (same ROS_DOMAIN_ID):

    python examples/external_controller.py --ros-args --params-file config/default.yaml \\
        -p pairing_token:=TOKEN

The token comes from the ``pairing_token`` parameter, else from the environment variable
``TETHER_PAIRING_TOKEN``. Gains: parameters ``rupp_a`` (default 6), ``rupp_b`` (default 4).
``verify_states`` (default true): false answers every state, for the open bench
(``command_seal: off``) where the controller does not know the token.
"""
import hashlib
import hmac
import math
import os
import secrets
import struct

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

PHYSICS = {  # the shared parameters this law needs, with the rig's defaults
    'orbit_radius': 6678137.0,  # r0 [m]
    'gravitational_parameter': 3.986004418e14,  # mu [m^3/s^2]
    'subsatellite_mass': 500.0,  # m [kg]
    'nominal_length': 20000.0,  # l* [m]
    'equilibrium': 'outward',  # or inward
    'tension_min': 5.0,  # smallest -T [N]
    'tension_max': 100.0,  # largest -T [N]
}
GAINS = {'rupp_a': 6.0, 'rupp_b': 4.0}
DEPTH = 2000  # keep-last depth of the rig's topics


def seal(token: str, instance: str, stamp_ns: int, tension: float) -> str:
    """``header.frame_id`` of a command: ``<instance>:<first 16 hex digits of
    HMAC-SHA256(token, instance | '|' | int64 LE stamp | float64 LE tension)>``."""
    payload = instance.encode() + b'|' + struct.pack('<q', stamp_ns) + struct.pack('<d', tension)
    return instance + ':' + hmac.new(token.encode(), payload, hashlib.sha256).hexdigest()[:16]


def state_sealed(token: str, state: JointState) -> bool:
    """Whether ``header.frame_id`` of a state is ``<body>:<first 16 hex digits of
    HMAC-SHA256(token, 'state|' body '|' int64 LE stamp, 9 float64 LE position, velocity,
    effort)>``: the plant's seal."""
    body, _, mac = state.header.frame_id.rpartition(':')
    values = [*state.position, *state.velocity, *state.effort]
    if len(values) != 9 or len(mac) != 16:
        return False
    stamp_ns = state.header.stamp.sec * 1_000_000_000 + state.header.stamp.nanosec
    payload = (b'state|' + body.encode() + b'|' + struct.pack('<q', stamp_ns)
               + struct.pack('<9d', *values))
    return hmac.compare_digest(
        mac, hmac.new(token.encode(), payload, hashlib.sha256).hexdigest()[:16])


class ExternalController(Node):
    def __init__(self) -> None:
        super().__init__('external_controller')
        p = {name: self.declare_parameter(name, default).value
             for name, default in (PHYSICS | GAINS).items()}
        self.verify_states = self.declare_parameter('verify_states', True).value
        self.token = self.declare_parameter('pairing_token', '').value \
            or os.environ.get('TETHER_PAIRING_TOKEN', '')
        r0, mu, ls = p['orbit_radius'], p['gravitational_parameter'], p['nominal_length']
        self.omega = math.sqrt(mu / r0 ** 3)
        rc = r0 + ls if p['equilibrium'] == 'outward' else r0 - ls
        self.u = self.omega ** 2 * abs(rc ** 3 - r0 ** 3) / rc ** 2
        self.m, self.ls, self.a, self.b = p['subsatellite_mass'], ls, p['rupp_a'], p['rupp_b']
        self.band = (-p['tension_max'], -p['tension_min'])
        self.instance = secrets.token_hex(4)  # 8 hex digits, drawn once per process
        self.foreign_states = 0  # states without the plant's seal: never answered
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(JointState, 'tether/tension_command', QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_subscription(JointState, 'tether/state', self.on_state, qos)
        self.get_logger().info(f'instance {self.instance}, Rupp a = {self.a:g}, b = {self.b:g}, '
                               f'nominal tension {-self.m * self.u:.6g} N; '
                               f'token {"set" if self.token else "EMPTY"}')

    def tension(self, length: float, rate: float) -> float:
        # T = -m (u + Omega^2 (a l~ + b v / Omega)) [N]
        t = -self.m * (self.u + self.omega ** 2 * (self.a * (length - self.ls)
                                                   + self.b * rate / self.omega))
        if not math.isfinite(t):
            t = -self.m * self.u  # never send a non-finite tension
        return min(max(t, self.band[0]), self.band[1])

    def on_state(self, state: JointState) -> None:
        if (self.verify_states and not state_sealed(self.token, state)) \
                or list(state.name) != ['phi', 'theta', 'length']:
            self.foreign_states += 1
            self.get_logger().warning(f'{self.foreign_states} state(s) without the plant\'s '
                                      'seal ignored', throttle_duration_sec=2.0)
            return
        t = self.tension(state.position[2], state.velocity[2])
        stamp_ns = state.header.stamp.sec * 1_000_000_000 + state.header.stamp.nanosec
        cmd = JointState()
        cmd.header.stamp = state.header.stamp  # the stamp of the state it answers
        cmd.header.frame_id = seal(self.token, self.instance, stamp_ns, t)
        cmd.name = ['length']
        cmd.effort = [t]
        self.pub.publish(cmd)


def main() -> None:
    rclpy.init()
    node = ExternalController()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
