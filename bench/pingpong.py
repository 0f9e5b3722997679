"""Bare rclpy lockstep ping-pong: the floor the middleware sets for the rig's loop.

Two processes, as in the rig: ``ping`` publishes a state-shaped JointState (stamp k) on
``tether/state`` and waits for ``pong``'s command-shaped JointState stamped k on
``tether/tension_command`` before it sends k + 1. The rig's topics, message type and QoS
(:func:`tether_rig.messages.rig_qos`), SingleThreadedExecutor, the next message sent from
the receive callback; no physics, no conversion. ``--clock`` adds what the rig adds on the
wire: ping publishes ``/clock`` before each state and pong runs with ``use_sim_time``.
On the rig's topics the real recorder can listen in (``--subscribers 2`` waits for it).

    python bench/pingpong.py pong --lifetime 120 [--clock]  # exits when ping has left
    python bench/pingpong.py ping --steps 20000 --warmup 500 --timeout 120 [--clock]

``ping`` prints ``warm`` when the warm-up is done, then one JSON line: steps, seconds,
round-trip percentiles [us], re-sends. An unanswered ping is re-sent after
``RESEND_AFTER_S``, as the plant does, so a message lost while discovery completes cannot
stall the loop.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from tether_rig import messages

PING_TOPIC = messages.STATE_TOPIC
PONG_TOPIC = messages.COMMAND_TOPIC
RESEND_AFTER_S = 0.075  # the plant's lockstep re-send interval
MATCH_TIMEOUT_S = 30.0
SPIN_TIMEOUT_S = 0.05
PING_CHECK_S = 0.2  # pong: how often it looks whether ping is still there


def state_template() -> JointState:
    return messages.state_to_msg((0.17, 0.0, 0.0, 0.0, 20_000.0, 0.0), 0, -40.0)


def set_stamp(msg: JointState, k: int) -> None:
    msg.header.stamp.sec = k // messages.NS_PER_S
    msg.header.stamp.nanosec = k % messages.NS_PER_S


def run_pong(lifetime: float, clock: bool) -> int:
    context = Context()
    rclpy.init(context=context)
    node = Node('bench_pong', context=context,
                parameter_overrides=[Parameter('use_sim_time', value=clock)])
    reply = messages.command_to_msg(-40.0, 0)
    pub = node.create_publisher(JointState, PONG_TOPIC, messages.rig_qos())

    def answer(msg: JointState) -> None:
        reply.header.stamp = msg.header.stamp
        pub.publish(reply)

    node.create_subscription(JointState, PING_TOPIC, answer, messages.rig_qos(publisher=False))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + lifetime
    next_check, ping_seen = 0.0, False
    try:
        while context.ok() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            now = time.monotonic()
            if now >= next_check:  # leave once ping has come and gone: no SIGINT needed
                next_check = now + PING_CHECK_S
                present = node.count_publishers(PING_TOPIC) > 0
                if ping_seen and not present:
                    break
                ping_seen = ping_seen or present
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    return 0


class Ping:
    def __init__(self, node: Node, steps: int, warmup: int, clock: bool) -> None:
        self.total = warmup + steps
        self.warmup = warmup
        self.msg = state_template()
        self.clock_msg = Clock()
        self.pub = node.create_publisher(JointState, PING_TOPIC, messages.rig_qos())
        self.clock_pub = node.create_publisher(Clock, messages.CLOCK_TOPIC,
                                               messages.rig_qos()) if clock else None
        node.create_subscription(JointState, PONG_TOPIC, self.on_pong,
                                 messages.rig_qos(publisher=False))
        self.k = 0
        self.resends = 0
        self.sent_at = 0.0
        self.rtt = np.empty(self.total)
        self.t_start = 0.0
        self.t_end = 0.0

    @property
    def done(self) -> bool:
        return self.k >= self.total

    def send(self) -> None:
        set_stamp(self.msg, self.k)
        self.sent_at = time.perf_counter()
        if self.clock_pub is not None:
            self.clock_msg.clock = self.msg.header.stamp
            self.clock_pub.publish(self.clock_msg)
        self.pub.publish(self.msg)

    def on_pong(self, msg: JointState) -> None:
        if self.done or messages.stamp_to_ns(msg.header.stamp) != self.k:
            return  # the answer to a re-sent ping
        now = time.perf_counter()
        self.rtt[self.k] = now - self.sent_at
        self.k += 1
        if self.k == self.warmup:
            self.t_start = now
            print('warm', flush=True)
        if self.done:
            self.t_end = now
            return
        self.send()

    def resend_if_due(self) -> None:
        if not self.done and time.perf_counter() - self.sent_at > RESEND_AFTER_S:
            self.resends += 1
            self.send()


def run_ping(steps: int, warmup: int, timeout: float, clock: bool, subscribers: int) -> int:
    context = Context()
    rclpy.init(context=context)
    node = Node('bench_ping', context=context)
    ping = Ping(node, steps, warmup, clock)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + MATCH_TIMEOUT_S
        while (ping.pub.get_subscription_count() < subscribers
               or node.count_publishers(PONG_TOPIC) == 0):
            if time.monotonic() > deadline:
                print(f'ping: not {subscribers} subscriber(s) and a pong within '
                      f'{MATCH_TIMEOUT_S:g} s', file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        ping.send()
        deadline = time.monotonic() + timeout
        while not ping.done:
            if time.monotonic() > deadline:
                print(f'ping: {ping.k} of {ping.total} round trips in {timeout:g} s',
                      file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=RESEND_AFTER_S / 3.0)
            ping.resend_if_due()
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    rtt_us = ping.rtt[warmup:] * 1e6
    print(json.dumps({
        'steps': steps, 'seconds': ping.t_end - ping.t_start,
        'rtt_us': {'p50': float(np.percentile(rtt_us, 50)),
                   'p99': float(np.percentile(rtt_us, 99)), 'max': float(rtt_us.max())},
        'resends': ping.resends}))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='role', required=True)
    p = sub.add_parser('pong', help='answer every ping')
    p.add_argument('--lifetime', type=float, required=True, help='exit after this many s')
    p.add_argument('--clock', action='store_true', help='run with use_sim_time')
    p = sub.add_parser('ping', help='send pings, time the round trips, print JSON')
    p.add_argument('--steps', type=int, required=True, help='timed round trips')
    p.add_argument('--warmup', type=int, required=True, help='untimed round trips first')
    p.add_argument('--timeout', type=float, required=True, help='give up after this many s')
    p.add_argument('--clock', action='store_true', help='publish /clock before each ping')
    p.add_argument('--subscribers', type=int, default=1,
                   help='start once this many subscriptions match tether/state')
    args = parser.parse_args()
    if args.role == 'pong':
        return run_pong(args.lifetime, args.clock)
    return run_ping(args.steps, args.warmup, args.timeout, args.clock, args.subscribers)


if __name__ == '__main__':
    sys.exit(main())
