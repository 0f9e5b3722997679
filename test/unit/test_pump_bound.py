"""Law pump against its time-optimal bound on configurations other than the one it was
tuned on (issue 14, "Done when": a configuration the tests generate, not only the shipped
ones). The law's parameters are normalised by the nominal tension T* = -m u and the orbit
rate, so the configurations keep the default case's band relative to T*
(5..100 N = 0.125..2.50 T*): :func:`tether_hil.offline.cases.scaled_plant`."""
import dataclasses
import json
import math
from pathlib import Path
from typing import Optional

import numpy as np
import pytest

from tether_controller.law import derive
from tether_controller.params import ControllerConfig, load_controller_config
from tether_hil.analysis.optimal import OptimalSettings, terminal_mask, time_optimal
from tether_hil.offline.cases import relative_band, scaled_plant
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.trajectory import Trajectory
from tether_sim.model import EARTH_EQUATORIAL_RADIUS, LENGTH, PHI, THETA
from tether_sim.params import PlantConfig, load_plant_config

ROOT = Path(__file__).resolve().parents[2]
PUMP = ROOT / 'config' / 'pump.yaml'
RATIO = 1.6  # issue 14's bound for the configurations other than the default case
PATH_THETA, PATH_LENGTH = math.radians(30.0), 0.5  # the path constraints [rad], [l*]
# config/cases/scaled_*.yaml: (altitude [m], l* [m], m [kg]), phi from 10 deg
SCALED = {'scaled_500km': (500e3, 8e3, 150.0), 'scaled_800km': (800e3, 35e3, 800.0)}


def generated_plant(seed: int) -> PlantConfig:
    """config/pump.yaml's plant at a seeded altitude (300..1000 km), l* (5..50 km) and mass
    (100..1000 kg), phi from 10 deg, the default's band relative to T*."""
    rng = np.random.default_rng(seed)
    return scaled_plant(load_plant_config(PUMP), rng.uniform(300e3, 1000e3),
                        rng.uniform(5e3, 50e3), rng.uniform(100.0, 1000.0), math.radians(10.0))


def pump_config(plant: PlantConfig) -> ControllerConfig:
    """config/pump.yaml's law on ``plant``'s system and band."""
    return dataclasses.replace(load_controller_config(PUMP), system=plant.system,
                               limits=plant.limits)


def orbits_to_target(plant: PlantConfig, traj: Trajectory, a1: float) -> Optional[float]:
    """The first time [orbits] from which the state stays in issue 14's terminal box (the
    bound's terminal condition) to the end of the run; None: not reached."""
    outside = np.flatnonzero(~terminal_mask(traj.states, plant.system, OptimalSettings(), a1))
    if outside.size and outside[-1] == traj.states.shape[0] - 1:
        return None
    first = outside[-1] + 1 if outside.size else 0
    return float(traj.stamps_ns[first]) / 1e9 / plant.system.orbit_period


def run_pump(plant: PlantConfig, orbits: float) -> Optional[float]:
    """Orbits to target under law pump, after asserting the path constraints and the band
    over the whole run."""
    law = derive(pump_config(plant))
    traj = simulate(plant, law, steps_for_orbits(plant, orbits))
    eq = plant.system.equilibrium_state()
    assert np.max(np.abs(traj.states[:, THETA] - eq[THETA])) <= PATH_THETA
    assert np.max(np.abs(traj.states[:, LENGTH] / eq[LENGTH] - 1.0)) <= PATH_LENGTH
    pulls = -traj.applied
    assert plant.limits.tension_min <= pulls.min() <= pulls.max() <= plant.limits.tension_max
    return orbits_to_target(plant, traj, law.a1)


@pytest.mark.parametrize('name', sorted(SCALED))
def test_scaled_cases_are_the_default_band_relative_to_the_nominal_tension(name):
    """config/cases/scaled_*.yaml are scaled_plant(config/pump.yaml's plant, ...), their band
    written to 4 decimals."""
    case = load_plant_config(ROOT / 'config' / 'cases' / f'{name}.yaml')
    built = scaled_plant(load_plant_config(PUMP), *SCALED[name], math.radians(10.0))
    assert case.system == built.system
    assert case.initial_offset == pytest.approx(built.initial_offset, abs=1e-15)
    assert relative_band(case) == pytest.approx(relative_band(load_plant_config(PUMP)),
                                                rel=1e-4)
    assert case.control_period == built.control_period


def test_scaled_plant_moves_only_what_it_is_given():
    base = load_plant_config(PUMP)
    plant = scaled_plant(base, 700e3, 10e3, 200.0, 0.1, band=(0.5, 2.0), control_period=20.0)
    assert plant.system.orbit_radius == EARTH_EQUATORIAL_RADIUS + 700e3
    nominal = plant.system.nominal_tension_magnitude()
    assert (plant.limits.tension_min, plant.limits.tension_max) == (0.5 * nominal,
                                                                    2.0 * nominal)
    assert plant.initial_offset[PHI] == 0.1 and not any(plant.initial_offset[1:])
    assert plant.control_period == 20.0
    assert dataclasses.replace(plant, system=base.system, limits=base.limits,
                               initial_offset=base.initial_offset, control_period=5.0) == base
    with pytest.raises(ValueError, match='tension'):
        scaled_plant(base, 700e3, 10e3, 200.0, 0.1, band=(2.0, 0.5))


@pytest.mark.parametrize('name', sorted(SCALED))
def test_pump_meets_the_scaled_cases_bounds(name):
    """Within 1.6 x the case's time-optimal orbits (docs/optimal/<name>.json, computed by
    `tether-hil optimal --guesses 3`; measured 1.382 of 0.930 = 1.49x and 1.410 of
    0.934 = 1.51x)."""
    bound = json.loads((ROOT / 'docs' / 'optimal' / f'{name}.json').read_text())
    assert bound['claim_met']
    reached = run_pump(load_plant_config(ROOT / 'config' / 'cases' / f'{name}.yaml'), 3.0)
    assert reached is not None and reached <= RATIO * bound['orbits_to_target']


def test_pump_meets_its_bound_on_a_generated_configuration():
    """Seed 0 (746 km, l* 17.1 km, 137 kg, 5 s hold): the bound computed here by
    time_optimal (the search and the nominal guess), re-simulated to its claim; law pump
    reaches the terminal box within 1.6 x it, inside the path constraints and the band."""
    plant = generated_plant(0)
    bound = time_optimal(plant, OptimalSettings(guesses=1))
    assert bound.claim_met, bound.claim_detail
    assert bound.orbits_to_target is not None
    reached = run_pump(plant, 3.0)
    assert reached is not None and reached <= RATIO * bound.orbits_to_target, (
        reached, bound.orbits_to_target)
