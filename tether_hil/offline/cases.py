"""Configurations scaled from another one: another altitude, tether length and mass, with
the band given in nominal tensions T* = -m u.

Law pump's parameters are normalised by T* and the orbit rate, so a band that is the same
*relative to T** should make another configuration the same problem for it (issue 14's
cross-check of the law against its time-optimal bound, ``test/unit/test_pump_bound.py``,
``config/cases/scaled_*.yaml``).
"""
from __future__ import annotations

import dataclasses
from typing import Optional

from tether_sim.model import EARTH_EQUATORIAL_RADIUS, PHI
from tether_sim.params import PlantConfig, TensionLimits


def relative_band(plant: PlantConfig) -> tuple[float, float]:
    """The band (-T_min, -T_max) of ``plant`` in its nominal tensions T* [-]."""
    nominal = plant.system.nominal_tension_magnitude()
    return plant.limits.tension_min / nominal, plant.limits.tension_max / nominal


def scaled_plant(base: PlantConfig, altitude: float, nominal_length: float, mass: float,
                 initial_phi: float, band: Optional[tuple[float, float]] = None,
                 control_period: Optional[float] = None) -> PlantConfig:
    """``base`` moved to another orbit, tether and subsatellite.

    Parameters
    ----------
    base : the configuration kept for everything else (equilibrium, mode, hold, faults).
    altitude : of the circular orbit above the Earth's equatorial radius [m].
    nominal_length : l* [m].
    mass : m, the subsatellite's [kg].
    initial_phi : the initial out-of-plane offset, the only one [rad].
    band : (-T_min, -T_max) in the new configuration's nominal tensions T*; None: the
        base's band relative to its own T* (:func:`relative_band`).
    control_period : [s]; None: the base's.

    Bad values raise ConfigError from the configuration's own validation.
    """
    system = dataclasses.replace(base.system,
                                 orbit_radius=EARTH_EQUATORIAL_RADIUS + altitude,
                                 subsatellite_mass=mass, nominal_length=nominal_length)
    low, high = relative_band(base) if band is None else band
    nominal = system.nominal_tension_magnitude()
    offset = [0.0] * len(base.initial_offset)
    offset[PHI] = initial_phi
    return dataclasses.replace(
        base, system=system, limits=TensionLimits(low * nominal, high * nominal),
        initial_offset=tuple(offset),
        control_period=base.control_period if control_period is None else control_period)
