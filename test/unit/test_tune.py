"""tune: its output is what the nodes read, and it meets the constraints it searched under."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from tether_controller.law import derive
from tether_controller.params import ControllerConfig, controller_values, load_controller_config
from tether_hil.analysis.replay.checks import DECAY_RTOL
from tether_hil.analysis.tune import TuneSettings, probe_offsets, tune, write_params
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import fitted_over_predicted
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'
DEFAULT = CONFIG / 'default.yaml'


SMALL_TUNE = dict(offset_fractions=(0.5, 1.0), orbits=2.0, settle_orbits=0.5,
                  pole_scales=(1.0, 1.5), m_steps=(0.0,), p_steps=(0.0, 1.0))


def test_tune_output_is_accepted_as_the_nodes_read_it_and_meets_its_constraints(tmp_path):
    plant = load_plant_config(DEFAULT)
    settings = TuneSettings(max_offset_deg=8.0, **SMALL_TUNE)
    result = tune(plant, load_controller_config(DEFAULT), settings)
    out = tmp_path / 'tuned.yaml'
    write_params(DEFAULT, result, out, 'test')
    # the nodes' path: the params file resolved per node, validated, derived
    tuned_plant = load_plant_config(out)
    assert tuned_plant == plant
    law = derive(ControllerConfig.from_values(controller_values(out)))
    assert law.predicted_decay_per_orbit == pytest.approx(result.best.predicted_decay_per_orbit,
                                                          rel=1e-12)
    assert result.gain >= 1.0 and result.best_verdict.feasible
    assert law.predicted_decay_per_orbit >= result.start.predicted_decay_per_orbit
    for _, offset in probe_offsets(settings, plant.system.nominal_length):
        config = dataclasses.replace(plant, initial_offset=offset)
        traj = simulate(config, law, steps_for_orbits(config, settings.orbits))
        assert not traj.clamped.any()  # the tension stayed in its band
        assert fitted_over_predicted(traj.stamps_ns, traj.states, law,
                                     settings.settle_orbits) == pytest.approx(
                                         1.0, abs=DECAY_RTOL)
