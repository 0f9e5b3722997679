"""The plant node in lockstep, driven by a scripted command sender in the test process."""
from __future__ import annotations

import math
import time

from sensor_msgs.msg import JointState

from tether_rig import messages, pairing
from tether_sim.params import load_plant_config
from tether_sim.plant import Plant

STEPS = 50
TIMEOUT_S = 30.0
WARN = 1


def scripted_tension(k: int) -> float:
    """Inside and outside the 5..100 N band, so clamping is exercised too."""
    return -40.0 + 70.0 * math.sin(0.37 * k)


def test_lockstep_matches_the_pure_plant(driver, start_node, params_file):
    path = params_file()
    received: list[tuple[int, tuple, float]] = []
    commands = driver.publisher(messages.COMMAND_TOPIC)

    def answer(msg: JointState) -> None:
        stamp, state, applied = messages.msg_to_state(msg)
        if not received or received[-1][0] != stamp:  # else a re-send: answer it again
            received.append((stamp, state, applied))
        if len(received) <= STEPS:
            commands.publish(driver.command(scripted_tension(len(received) - 1), stamp))

    driver.subscribe(messages.STATE_TOPIC, answer)
    plant = start_node('plant', path)
    driver.spin_until(lambda: len(received) > STEPS, TIMEOUT_S, f'{STEPS + 1} states')
    assert plant.stop() == 0  # SIGINT: a clean exit

    plant = Plant(load_plant_config(path))
    expected = [(plant.stamp_ns, plant.state, 0.0)]
    for k in range(STEPS):
        report = plant.step(scripted_tension(k))
        expected.append((plant.stamp_ns, plant.state, report.applied_tension))
    # The same code on the same float64 values: equality is exact, not approximate.
    assert received[:STEPS + 1] == expected
    assert plant.clamp_count > 0


def test_lockstep_steps_one_period_per_answer(driver, start_node, params_file):
    """Answered by a minimal node, the plant steps exactly one period per command (its
    throughput is a benchmark: bench/run.py)."""
    steps = 2000
    commands = driver.publisher(messages.COMMAND_TOPIC)
    stamps: list[int] = []

    def answer(msg: JointState) -> None:
        stamp = messages.stamp_to_ns(msg.header.stamp)
        if not stamps or stamps[-1] != stamp:  # else a re-send: answer it again
            stamps.append(stamp)
        commands.publish(driver.command(-40.0, stamp))

    driver.subscribe(messages.STATE_TOPIC, answer)
    start_node('plant', params_file())
    driver.spin_until(lambda: len(stamps) >= 10, TIMEOUT_S, 'the loop to start')
    n0 = len(stamps)
    driver.spin_until(lambda: len(stamps) >= n0 + steps, TIMEOUT_S, f'{steps} more steps')
    period = stamps[1] - stamps[0]
    assert all(b - a == period for a, b in zip(stamps, stamps[1:]))


def test_unanswered_state_is_re_sent(driver, start_node, params_file):
    """Ignored: the first delivery of state 0 (start-up) and of state 3 (running)."""
    commands = driver.publisher(messages.COMMAND_TOPIC)
    period = 5 * messages.NS_PER_S
    deliveries: list[tuple[int, float]] = []

    def answer_all_but_first_deliveries(msg: JointState) -> None:
        stamp = messages.stamp_to_ns(msg.header.stamp)
        deliveries.append((stamp, time.monotonic()))
        if stamp in (0, 3 * period) and [s for s, _ in deliveries].count(stamp) == 1:
            return
        commands.publish(driver.command(-40.0, stamp))

    driver.subscribe(messages.STATE_TOPIC, answer_all_but_first_deliveries)
    start_node('plant', params_file())
    driver.spin_until(lambda: deliveries[-1][0] >= 5 * period if deliveries else False,
                      TIMEOUT_S, 'the loop to go on after ignored states')

    def gap(stamp: int) -> float:
        times = [t for s, t in deliveries if s == stamp]
        assert len(times) >= 2, f'state at {stamp} ns was not re-sent'
        return times[1] - times[0]
    assert 0.05 <= gap(0) < 0.9  # start-up: RESEND_START_S
    assert 0.9 <= gap(3 * period) < 3.0  # running: RESEND_RUNNING_S


def test_bad_commands_are_counted_and_ignored(driver, start_node, params_file):
    commands = driver.publisher(messages.COMMAND_TOPIC)
    states: list[int] = []
    driver.subscribe(messages.STATE_TOPIC,
                     lambda m: states.append(messages.stamp_to_ns(m.header.stamp)))
    plant = start_node('plant', params_file())
    driver.spin_until(lambda: states, TIMEOUT_S, 'the first state')
    driver.wait_matched(commands)
    stamp = states[0]

    nan = JointState(name=['length'], effort=[math.nan])
    wrong_name = JointState(name=['reel'], effort=[-40.0])
    wrong_length = JointState(name=['length'], effort=[-40.0, -41.0])
    stale = driver.command(-40.0, stamp + 1)
    for msg in (nan, wrong_name, wrong_length):
        msg.header.stamp = messages.ns_to_stamp(stamp)
    nan.header.frame_id = pairing.seal('', driver.instance, stamp, math.nan)  # a sealed NaN
    for msg in (nan, wrong_name, wrong_length):
        commands.publish(msg)
    commands.publish(stale)
    driver.spin_for(0.2)
    assert set(states) == {stamp}  # nothing above moved the plant
    commands.publish(driver.command(-40.0, stamp))
    driver.spin_until(lambda: max(states) > stamp, TIMEOUT_S, 'a step after a good command')

    driver.diagnostics.clear()
    _, _, values = driver.status(
        'tether_plant', lambda lvl, msg, v: int(v['bad_commands']) >= 3, TIMEOUT_S,
        'bad_commands >= 3')
    assert values['bad_commands'] == '3'
    assert values['stale_commands'] == '1'
    assert values['accepted_commands'] == '1'
    assert plant.running()
    assert 'ignoring bad command' in plant.output()


def test_wait_for_subscribers_and_stop_after_steps(driver, start_node, params_file):
    commands = driver.publisher(messages.COMMAND_TOPIC)
    stamps: list[int] = []

    def answer(msg: JointState) -> None:
        stamps.append(messages.stamp_to_ns(msg.header.stamp))
        commands.publish(driver.command(-40.0, stamps[-1]))

    first = driver.subscribe(messages.STATE_TOPIC, answer)
    plant = start_node('plant', params_file(plant={'wait_for_subscribers': 2,
                                                   'stop_after_steps': 20}))
    driver.spin_until(lambda: first.get_publisher_count() > 0, TIMEOUT_S, 'the plant')
    driver.spin_for(0.5)
    assert stamps == []  # one subscriber of two: the plant holds its first state
    driver.subscribe(messages.STATE_TOPIC, lambda m: None)
    driver.spin_until(lambda: not plant.running(), TIMEOUT_S, 'the plant to stop')
    assert plant.wait(0) == 0
    driver.spin_for(0.2)  # take what is still queued here
    assert stamps[0] == 0
    assert max(stamps) == 20 * 5 * messages.NS_PER_S
    assert 'stopped after 20 steps' in plant.output()


def test_silent_controller_lockstep_steps_fail_safe_and_recovers(driver, start_node,
                                                                 params_file):
    """After lockstep_timeout of wall time without an answer the plant steps under the
    nominal tension (no hang), flags it, and returns to lockstep with the next command."""
    path = params_file(plant={'lockstep_timeout': 0.3})
    nominal = -load_plant_config(path).system.nominal_tension_magnitude()
    commands = driver.publisher(messages.COMMAND_TOPIC)
    period = 5 * messages.NS_PER_S
    states: dict[int, float] = {}  # stamp -> applied T of the step that led there
    answer_all = [False]  # at first only the states before 5 periods

    def answer(msg: JointState) -> None:
        stamp, _, applied = messages.msg_to_state(msg)
        states[stamp] = applied
        if answer_all[0] or stamp < 5 * period:
            commands.publish(driver.command(-40.0, stamp))

    driver.subscribe(messages.STATE_TOPIC, answer)
    plant = start_node('plant', path)
    driver.spin_until(lambda: 5 * period in states, TIMEOUT_S, 'five answered steps')
    level, message, values = driver.status(
        'tether_plant', lambda lvl, msg, v: v['fail_safe'] == 'True', TIMEOUT_S,
        'fail_safe True')
    assert level == WARN and 'fail-safe' in message
    driver.spin_until(lambda: 8 * period in states, TIMEOUT_S, 'fail-safe steps')
    assert states[period] == -40.0
    assert states[6 * period] == states[7 * period] == nominal  # stepped, not hung
    answer_all[0] = True
    driver.diagnostics.clear()
    _, _, values = driver.status('tether_plant', lambda lvl, msg, v: v['fail_safe'] == 'False',
                                 TIMEOUT_S, 'fail_safe False')
    fail_safe_steps = int(values['lockstep_fail_safe_steps'])
    assert fail_safe_steps >= 3
    driver.spin_until(lambda: max(states) >= (8 + fail_safe_steps) * period, TIMEOUT_S,
                      'lockstep again')
    assert states[max(states)] == -40.0
    out = plant.output()
    assert 'lockstep_timeout' in out and 'leaving fail-safe' in out
