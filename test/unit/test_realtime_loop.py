"""The realtime loop's pure logic (tether_sim.loop): deadlines, overruns, period error,
the wait to a deadline, the loop itself; and the plant_rate / realtime_priority bounds."""
from __future__ import annotations

import math
import threading

import pytest

from tether_rig.errors import ConfigError
from tether_sim.loop import (SPIN_SLACK_NS, DeadlineSchedule, SpinMargin,
                             request_realtime, run_loop, wait_until)
from tether_sim.params import PlantConfig, load_plant_config

MS = 1_000_000  # [ns]


def test_deadlines_are_absolute_so_late_starts_do_not_drift():
    schedule = DeadlineSchedule(MS)
    schedule.start(10 * MS)
    starts = []
    for jitter in (300_000, 0, 900_000, 50_000, 0):  # each start late by up to 0.9 period
        starts.append(schedule.deadline_ns + jitter)
        assert schedule.begin(starts[-1]) is False
    assert schedule.deadline_ns == 16 * MS  # still on the grid: 10 ms + 6 periods
    assert schedule.overruns == 0 and schedule.steps == 5
    errors = [abs(b - a - MS) for a, b in zip([10 * MS] + starts, starts)]
    assert schedule.errors.count == 5
    assert schedule.errors.max_s == pytest.approx(max(errors) / 1e9)


def test_an_overrun_is_counted_and_re_anchors_the_schedule():
    schedule = DeadlineSchedule(MS)
    schedule.start(0)
    assert schedule.begin(MS) is False
    late = 2 * MS + MS + 1  # more than one period after its deadline (2 ms)
    assert schedule.begin(late) is True
    assert schedule.overruns == 1
    assert schedule.deadline_ns == late + MS  # slips instead of bursting to catch up
    assert schedule.begin(late + MS) is False
    assert schedule.deadline_ns == late + 2 * MS
    exactly_one_late = schedule.deadline_ns + MS  # one period late is not yet an overrun
    assert schedule.begin(exactly_one_late) is False and schedule.overruns == 1
    summary = schedule.summary()
    assert summary['overruns'] == '1' and summary['period_count'] == '4'
    assert float(summary['period_err_max_ms']) == pytest.approx(
        (late - MS - MS) / 1e6)  # the longest gap, 2 ms + 1 ns over 1 ms


def test_summary_before_two_steps_is_nan_and_periods_are_checked():
    values = DeadlineSchedule(MS).summary()
    assert values['overruns'] == '0' and math.isnan(float(values['period_err_p99_ms']))
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError, match='period_ns'):
            DeadlineSchedule(bad)


class FakeClock:
    """A steady clock [ns] that advances by ``tick`` per read and by each sleep."""

    def __init__(self, start: int = 0, tick: int = 1_000) -> None:
        self.now, self.tick, self.sleeps = start, tick, []

    def __call__(self) -> int:
        self.now += self.tick
        return self.now

    def sleep(self, seconds: float) -> bool:
        self.sleeps.append(seconds)
        self.now += round(seconds * 1e9)
        return False


def test_wait_sleeps_to_the_spin_margin_then_busy_waits_to_the_deadline():
    clock = FakeClock()
    now = wait_until(10 * MS, clock, clock.sleep, SpinMargin(10 * MS, ns=300_000))
    assert clock.sleeps == [pytest.approx((10 * MS - 1_000 - 300_000) / 1e9)]
    assert 10 * MS <= now < 10 * MS + 1_000  # within one clock read of the deadline
    near = FakeClock(start=10 * MS - 100_000)
    assert wait_until(10 * MS, near, near.sleep, SpinMargin(10 * MS, ns=300_000)) >= 10 * MS
    assert near.sleeps == []  # inside the margin: busy-wait only
    past = FakeClock(start=20 * MS)
    assert wait_until(10 * MS, past, past.sleep, SpinMargin(MS)) == 20 * MS + 1_000  # late


def test_wait_returns_none_when_the_sleep_is_told_to_stop():
    clock = FakeClock()
    assert wait_until(10 * MS, clock, lambda seconds: True, SpinMargin(MS)) is None


class LateClock(FakeClock):
    """Its sleeps come back ``late`` ns after they were due."""

    def __init__(self, late: int) -> None:
        super().__init__()
        self.late = late

    def sleep(self, seconds: float) -> bool:
        super().sleep(seconds)
        self.now += self.late
        return False


def test_a_late_wake_up_raises_the_margin_so_the_next_deadline_is_kept():
    clock, margin = LateClock(late=2_300_000), SpinMargin(10 * MS, ns=MS)
    first = wait_until(10 * MS, clock, clock.sleep, margin)
    assert first > 11 * MS  # the 1 ms margin did not cover a 2.3 ms late wake-up
    assert margin.ns == 2_300_000 + 1_000 + SPIN_SLACK_NS and margin.late_max_ns == 2_301_000
    assert 20 * MS <= wait_until(20 * MS, clock, clock.sleep, margin) < 20 * MS + 1_000


def test_the_margin_decays_to_the_slack_and_keeps_to_a_share_of_the_period():
    margin = SpinMargin(10 * MS, ns=3 * MS)
    for _ in range(20_000):
        margin.observe(0)
    assert margin.ns == SPIN_SLACK_NS  # on time: the slack alone
    margin.observe(50 * MS)
    assert margin.ns == 10 * MS // 3  # at most a third of the period busy
    fast = SpinMargin(MS)  # 1 kHz: the ceiling (333 us) is below the default 1 ms
    assert fast.ns > fast.ceiling_ns and fast.ceiling_ns == MS // 3
    clock = FakeClock()
    wait_until(MS, clock, clock.sleep, fast)
    assert clock.sleeps == [pytest.approx((MS - 1_000 - MS // 3) / 1e9)]
    assert fast.summary() == {'spin_margin_ms': '0.333', 'wake_late_max_ms': '0.001'}


def test_run_loop_steps_at_each_deadline_until_the_step_says_stop():
    clock = FakeClock(tick=10_000)
    schedule = DeadlineSchedule(MS)
    schedule.start(clock())
    begun = []

    def step() -> bool:
        begun.append(clock.now)
        return len(begun) < 5

    stop = threading.Event()
    stop.wait = clock.sleep  # the fake clock's sleep, never told to stop
    run_loop(schedule, step, stop, threading.Lock(), SpinMargin(MS, ns=200_000), clock)
    assert len(begun) == 5 and schedule.steps == 5 and schedule.overruns == 0
    assert all(b >= (k + 1) * MS + 10_000 for k, b in enumerate(begun))
    assert float(schedule.summary()['period_err_max_ms']) < 0.05


def test_run_loop_ends_when_stop_is_set():
    stop = threading.Event()
    stop.set()
    schedule = DeadlineSchedule(MS)
    run_loop(schedule, lambda: pytest.fail('stepped after stop'), stop, threading.Lock(),
             SpinMargin(MS))
    assert schedule.steps == 0


def test_request_realtime_zero_asks_for_nothing():
    assert request_realtime(0) == 'normal scheduling (realtime_priority 0)'


def config(tmp_path, **plant) -> PlantConfig:
    import yaml
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump({'tether_plant': {'ros__parameters': plant}}))
    return load_plant_config(path)


def test_plant_rate_defaults_to_one_step_per_control_period(tmp_path):
    plain = config(tmp_path)
    assert plain.plant_rate == 0.0 and plain.physics_period == plain.control_period
    assert plain.step_ns == 5_000_000_000
    fast = config(tmp_path, mode='realtime', plant_rate=1000.0)
    assert fast.physics_period == 1e-3 and fast.step_ns == 1_000_000


@pytest.mark.parametrize('plant, match', [
    ({'plant_rate': 100.0}, 'must be 0 in lockstep mode'),
    ({'mode': 'realtime', 'plant_rate': 0.1}, r'must be 0 or in \[1/control_period'),
    ({'mode': 'realtime', 'plant_rate': 20_000.0}, 'must be 0 or in'),
    ({'mode': 'realtime', 'plant_rate': float('nan')}, 'must be a finite number'),
    ({'mode': 'realtime', 'plant_rate': 5000.0, 'time_scale': 10.0},
     r'1 / \(plant_rate time_scale\)'),
    ({'mode': 'realtime', 'plant_rate': 10.0, 'command_delay_periods': 2},
     'command_delay_periods = 2: must be 0 with plant_rate'),
    ({'mode': 'realtime', 'plant_rate': 10.0, 'command_drop_probability': 0.1},
     'command_drop_probability'),
    ({'mode': 'realtime', 'realtime_priority': 100}, 'realtime_priority = 100'),
    ({'mode': 'realtime', 'realtime_priority': -1}, 'realtime_priority = -1'),
])
def test_plant_rate_and_priority_bounds(tmp_path, plant, match):
    with pytest.raises(ConfigError, match=match):
        config(tmp_path, **plant)
