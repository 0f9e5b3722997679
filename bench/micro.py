"""In-process figures: per-step costs, the offline closed loop, its profile, the derivation.

Each figure is the per-call time of ``number`` calls, repeated ``repeat`` times
(:class:`common.Spread` of the repeats). One core, no ROS graph (rclpy serialisation needs
no context).
"""
from __future__ import annotations

import cProfile
import io
import pstats
import tempfile
import time
import timeit
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from common import Spread

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil import bag
from tether_hil.offline.loop import simulate
from tether_rig import messages
from tether_sim.params import load_plant_config
from tether_sim.plant import Plant

BAG_MESSAGES = 20_000  # per repeat of the bag write figure


def per_call_us(fn: Callable[[], object], number: int, repeat: int) -> Spread:
    return Spread.of([1e6 * t / number
                      for t in timeit.Timer(fn).repeat(repeat=repeat, number=number)])


def step_costs(params: Path, number: int, repeat: int) -> dict[str, Spread]:
    """Microseconds per call of each piece of one control step."""
    config = load_plant_config(params)
    law = derive(load_controller_config(params))
    plant = Plant(config)
    state, stamp = plant.state, 5_000_000_000
    tension = law.command(state)[0]
    state_msg = messages.state_to_msg(state, stamp, tension)
    command_msg = messages.command_to_msg(tension, stamp)
    state_cdr, command_cdr = messages.serialize(state_msg), messages.serialize(command_msg)

    def plant_step() -> None:
        plant.step(tension)
        plant.state = state  # stay at the same point: every call does the same work

    return {
        'TensionLaw.command': per_call_us(lambda: law.command(state), number, repeat),
        'Plant.step': per_call_us(plant_step, number, repeat),
        'state_to_msg': per_call_us(lambda: messages.state_to_msg(state, stamp, tension),
                                    number, repeat),
        'msg_to_state': per_call_us(lambda: messages.msg_to_state(state_msg), number, repeat),
        'command_to_msg': per_call_us(lambda: messages.command_to_msg(tension, stamp),
                                      number, repeat),
        'msg_to_command': per_call_us(lambda: messages.msg_to_command(command_msg), number,
                                      repeat),
        'serialize (state)': per_call_us(lambda: messages.serialize(state_msg), number,
                                         repeat),
        'serialize (command)': per_call_us(lambda: messages.serialize(command_msg), number,
                                           repeat),
        'deserialize (state)': per_call_us(
            lambda: messages.deserialize(state_cdr, messages.STATE_TOPIC), number, repeat),
        'deserialize (command)': per_call_us(
            lambda: messages.deserialize(command_cdr, messages.COMMAND_TOPIC), number,
            repeat),
    }


@dataclass(frozen=True)
class BagWrite:
    us_per_message: Spread  # BagWriter.write, chunking, compression and flushes included
    payload_mb_per_s: Spread  # CDR bytes handed in per second of write calls
    file_bytes_per_message: float  # the finished .mcap / messages
    cdr_bytes: int  # one state message


def bag_write(repeat: int, messages_per_repeat: int = BAG_MESSAGES) -> BagWrite:
    """BagWriter.write of state messages as the recorder writes them (one topic)."""
    state_msg = messages.state_to_msg((0.17, 0.0, 0.0, 0.0, 20_000.0, 0.0), 0, -40.0)
    spec = bag.TopicSpec(
        name='/' + messages.STATE_TOPIC, type_name=messages.type_name(type(state_msg)),
        definition=messages.message_definition(type(state_msg)),
        qos_yaml=bag.qos_yaml([bag.QosProfile('reliable', 'volatile', 'keep_last', 10)]))
    times, sizes = [], []
    cdr = b''
    with tempfile.TemporaryDirectory(prefix='bench_bag_') as tmp:
        for r in range(repeat):
            payloads = []
            for k in range(messages_per_repeat):  # distinct values, as in a real run
                msg = messages.state_to_msg((0.17 - 1e-6 * k, 1e-7, 1e-5 * k, 0.0,
                                             20_000.0 + k, 0.0), k * 5 * 10 ** 9, -40.0)
                payloads.append(messages.serialize(msg))
            cdr = payloads[0]
            writer = bag.BagWriter(Path(tmp) / f'bag{r}', [spec], metadata={})
            topic = spec.name
            start = time.perf_counter()
            for k, data in enumerate(payloads):
                writer.write(topic, data, k * 5 * 10 ** 9)
            times.append(time.perf_counter() - start)
            writer.close()
            sizes.append(writer.path.stat().st_size)
    n = messages_per_repeat
    return BagWrite(
        us_per_message=Spread.of([1e6 * t / n for t in times]),
        payload_mb_per_s=Spread.of([n * len(cdr) / t / 1e6 for t in times]),
        file_bytes_per_message=sizes[-1] / n, cdr_bytes=len(cdr))


@dataclass(frozen=True)
class Offline:
    steps_per_s: Spread
    orbits_per_min: Spread
    steps: int
    profile: list[tuple[str, int, float, float]]  # function, calls, tottime s, cumtime s
    profile_total_s: float


def offline(params: Path, steps: int, repeat: int, top: int = 12) -> Offline:
    """``tether_hil.offline.loop.simulate`` (the law and the plant, no ROS) on one core."""
    config = load_plant_config(params)
    law = derive(load_controller_config(params))
    rates = []
    for _ in range(repeat):
        start = time.perf_counter()
        simulate(config, law, steps)
        rates.append(steps / (time.perf_counter() - start))
    orbits_per_step = config.control_period / config.system.orbit_period
    profiler = cProfile.Profile()
    profiler.enable()
    simulate(config, law, steps)
    profiler.disable()
    stats = pstats.Stats(profiler, stream=io.StringIO())
    rows = []
    for (path, line, func), (_, calls, tottime, cumtime, _) in stats.stats.items():
        where = f'{Path(path).parent.name}/{Path(path).name}:{line}' if line else path
        rows.append((f'{func} ({where})', calls, tottime, cumtime))
    rows.sort(key=lambda r: r[2], reverse=True)
    return Offline(Spread.of(rates), Spread.of([60.0 * r * orbits_per_step for r in rates]),
                   steps, rows[:top], stats.total_tt)


def derivation_ms(params: Path, repeat: int) -> Spread:
    """``derive`` of the params file's law (what the controller does at start-up)."""
    config = load_controller_config(params)
    return Spread.of([1e3 * t for t in timeit.Timer(lambda: derive(config)).repeat(
        repeat=repeat, number=1)])
