"""The campaign's samples (:func:`sample`): every parameter from its own generator seeded with
(seed, its name), all samples up front, so the values do not depend on the chunking, on the workers
or on the other dispersions; each sample's ``fault_seed`` likewise. Every sample runs under
every law (common random numbers); a table row is one (sample, law).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

from tether_hil.analysis.campaign.spec import (COMMAND_FAULTS, INTEGERS, PHYSICS, SENSOR_FIELDS,
                                               Campaign)
from tether_rig.errors import ConfigError
from tether_rig.names import STATE_NAMES
from tether_sim.params import PlantConfig


def base_value(plant: PlantConfig, parameter: str) -> float:
    """The base case's value of a dispersible parameter."""
    name, _, channel = parameter.partition('.')
    if name in PHYSICS:
        return float(getattr(plant.system, name))
    if name == 'initial_offset':
        return float(plant.initial_offset[STATE_NAMES.index(channel)])
    if name in SENSOR_FIELDS:
        return float(getattr(plant.faults, SENSOR_FIELDS[name])[STATE_NAMES.index(channel)])
    return float(getattr(plant.faults, COMMAND_FAULTS[name]))


def _stream(seed: int, name: str) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        [seed, *name.encode()])))


def sample(campaign: Campaign, plant: PlantConfig) -> dict[str, np.ndarray]:
    """Every dispersed parameter's samples, and ``fault_seed``: (samples,) each."""
    out = {}
    for d in campaign.dispersions:
        try:
            values = d.draw(base_value(plant, d.parameter),
                            _stream(campaign.seed, d.parameter).random(campaign.samples))
        except ConfigError as err:
            raise ConfigError(f'{campaign.source}: {err}') from None
        out[d.parameter] = np.rint(values).astype(np.int64) if d.parameter in INTEGERS \
            else values
    out['fault_seed'] = _stream(campaign.seed, 'fault_seed').integers(
        0, 2 ** 63, campaign.samples, dtype=np.int64)
    return out


def sample_plant(plant: PlantConfig, values: Mapping[str, Any]) -> PlantConfig:
    """The base plant with one sample's ``values`` (parameter: value); ConfigError when
    the sample is not a valid plant."""
    system = dataclasses.replace(plant.system, **{k: float(values[k]) for k in PHYSICS
                                                  if k in values})
    offset = list(plant.initial_offset)
    sensor = {name: list(getattr(plant.faults, name)) for name in SENSOR_FIELDS.values()}
    command = {}
    for parameter, value in values.items():
        name, _, channel = parameter.partition('.')
        if name == 'initial_offset':
            offset[STATE_NAMES.index(channel)] = float(value)
        elif name in SENSOR_FIELDS:
            sensor[SENSOR_FIELDS[name]][STATE_NAMES.index(channel)] = float(value)
        elif name in COMMAND_FAULTS:
            command[COMMAND_FAULTS[name]] = int(value) if name in INTEGERS else float(value)
    faults = dataclasses.replace(plant.faults, seed=int(values['fault_seed']), **command,
                                 **{k: tuple(v) for k, v in sensor.items()})
    return dataclasses.replace(plant, system=system, initial_offset=tuple(offset),
                               faults=faults)


def sample_plants(campaign: Campaign, plant: PlantConfig,
                  values: Mapping[str, np.ndarray]) -> list[PlantConfig]:
    """Every sample's plant, checked before any work: ConfigError naming the sample."""
    out = []
    for i in range(campaign.samples):
        row = {k: v[i] for k, v in values.items()}
        try:
            out.append(sample_plant(plant, row))
        except ConfigError as err:
            shown = ', '.join(f'{k} = {v:.6g}' for k, v in row.items() if k != 'fault_seed')
            raise ConfigError(f'{campaign.source}: sample {i} ({shown}) is not a valid plant: '
                              f'{err} (bound the dispersion, e.g. a truncated_normal)') from None
    return out
