"""The fault core (tether_sim.faults) through the plant that owns it (no rclpy)."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.offline.loop import simulate
from tether_sim.faults import FaultConfig, ScheduledFault
from tether_sim.params import load_plant_config
from tether_sim.plant import Plant

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
BASE = load_plant_config(CONFIG)
NOMINAL = -BASE.system.nominal_tension_magnitude()  # -40.03 N
PERIOD = BASE.control_period  # 5 s


def plant(**faults) -> Plant:
    return Plant(dataclasses.replace(BASE, faults=FaultConfig(**faults)))


def applied_for(p: Plant, commands) -> list[float]:
    return [p.step(t).applied_tension for t in commands]


def test_no_fault_is_the_plain_plant():
    p = plant()
    assert p.measured == p.state
    assert applied_for(p, [-30.0, -120.0, -2.0]) == [-30.0, -100.0, -5.0]  # band only
    assert p.measured == p.state and not any(p.faults.counts.values())
    assert FaultConfig().active() == []


def test_sensor_bias_noise_and_quantisation_are_seeded():
    std = (1e-3, 1e-6, 2e-3, 1e-6, 1.0, 1e-3)
    bias = (0.01, 0.0, 0.0, 0.0, -2.0, 0.0)
    one, two = plant(sensor_noise_std=std, sensor_bias=bias, seed=3), \
        plant(sensor_noise_std=std, sensor_bias=bias, seed=3)
    other = plant(sensor_noise_std=std, sensor_bias=bias, seed=4)
    errors = []
    for _ in range(2000):
        errors.append(np.subtract(one.measured, one.state))
        assert one.measured == two.measured
        for p in (one, two, other):
            p.step(NOMINAL)
    assert one.measured != other.measured
    errors = np.array(errors)
    assert np.allclose(errors.mean(axis=0), bias, atol=4 * np.array(std) / math.sqrt(2000))
    assert np.allclose(errors.std(axis=0), std, rtol=0.1)
    q = plant(sensor_quantum=(0.0, 0.0, 0.0, 0.0, 0.5, 0.0))
    q.step(-60.0)
    assert q.measured[4] % 0.5 == 0.0 and abs(q.measured[4] - q.state[4]) <= 0.25
    assert q.measured[:4] == q.state[:4]


def test_delay_holds_the_nominal_tension_then_shifts_the_commands():
    commands = [-30.0, -31.0, -32.0, -33.0, -34.0]
    expected = [NOMINAL, NOMINAL, -30.0, -31.0, -32.0]
    assert applied_for(plant(delay_periods=2), commands) == expected


def test_drops_hold_the_last_delivered_command_at_the_configured_rate():
    p = plant(drop_probability=0.1, seed=1)
    commands = [-30.0 - 0.001 * k for k in range(20000)]
    applied = applied_for(p, commands)
    dropped = p.faults.counts['dropped']
    assert dropped == pytest.approx(2000, abs=4 * math.sqrt(20000 * 0.09))
    held = [k for k in range(1, len(commands)) if applied[k] == applied[k - 1]]
    assert len(held) == dropped - (applied[0] == NOMINAL)
    assert applied_for(plant(drop_probability=0.1, seed=1), commands) == applied  # seeded


def test_actuator_lag_is_the_exact_first_order_response():
    tau = 20.0
    p = plant(actuator_time_constant=tau)
    applied = applied_for(p, [-60.0] * 10)
    expected = [-60.0 + (NOMINAL + 60.0) * math.exp(-(k + 1) * PERIOD / tau) for k in range(10)]
    assert applied == pytest.approx(expected, rel=1e-12)


def test_rate_limit_bounds_each_change():
    p = plant(actuator_rate_limit=1.0)  # 5 N per 5 s period
    applied = applied_for(p, [-60.0] * 6)  # 19.97 N to go from the nominal -40.03 N
    assert applied[:3] == pytest.approx([NOMINAL - 5.0 * (k + 1) for k in range(3)])
    assert applied[3:] == [-60.0] * 3
    assert p.faults.counts['rate_limited'] == 3


def test_scheduled_windows_hold_for_t1_le_t_lt_t2():
    p = plant(schedule=(ScheduledFault('controller_silent', 10.0, 20.0),
                        ScheduledFault('tension_stuck', 30.0, 40.0, -70.0)))
    # steps start at t = 0, 5, ..., 45 s
    assert applied_for(p, [-30.0] * 10) == [-30.0, -30.0, NOMINAL, NOMINAL, -30.0, -30.0,
                                            -70.0, -70.0, -30.0, -30.0]
    assert p.faults.counts['silent'] == 2 and p.faults.counts['stuck'] == 2


def test_lag_continues_from_a_stuck_tension():
    p = plant(actuator_time_constant=5.0,
              schedule=(ScheduledFault('tension_stuck', 0.0, 5.0, -80.0),))
    stuck, after = applied_for(p, [-30.0, -30.0])
    assert stuck == -80.0
    assert after == pytest.approx(-30.0 - 50.0 * math.exp(-1.0))


def test_faulted_simulation_is_reproducible_and_differs_from_nominal():
    law = derive(load_controller_config(CONFIG))
    config = dataclasses.replace(BASE, faults=FaultConfig(
        sensor_noise_std=(2e-3, 1e-6, 2e-3, 1e-6, 1.0, 1e-3), drop_probability=0.2,
        delay_periods=1, actuator_time_constant=10.0, seed=5))
    a, b = simulate(config, law, 300), simulate(config, law, 300)
    nominal = simulate(BASE, law, 300)
    for field in ('states', 'measured', 'commanded', 'applied'):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert not np.array_equal(a.states, nominal.states)
    assert np.array_equal(nominal.measured, nominal.states)
