"""Params fuzz, the node half: the plant node given mutated params files (the mutations of
``test/unit/test_params_fuzz.py``, a few seeds) either runs or exits with status 2 and one
ERROR line, never a traceback, within a deadline.
"""
from __future__ import annotations

import importlib.util
import random
from pathlib import Path

import pytest

UNIT_FUZZ = Path(__file__).resolve().parents[1] / 'unit' / 'test_params_fuzz.py'
SEEDS = range(100, 106)  # not the unit test's seeds: other files
UP_TIMEOUT_S = 30.0


def load_fuzz():
    spec = importlib.util.spec_from_file_location('params_fuzz', UNIT_FUZZ)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FUZZ = load_fuzz()


@pytest.mark.parametrize('seed', SEEDS)
def test_plant_node_runs_or_refuses_a_mutated_file_cleanly(seed, driver, start_node, tmp_path):
    path = tmp_path / 'params.yaml'
    path.write_text(FUZZ.mutate((FUZZ.CONFIG / 'default.yaml').read_text(),
                                random.Random(f'node-{seed}')))
    plant = start_node('plant', path)
    driver.spin_until(lambda: not plant.running() or any(
        d[0] == 'tether_plant' for d in driver.diagnostics), UP_TIMEOUT_S,
        'the plant to exit or to publish its status')
    out = plant.output()
    assert 'Traceback' not in out, out
    if not plant.running():
        assert plant.wait(0) == 2, out
        assert len([line for line in out.splitlines() if '[ERROR]' in line
                    and 'tether_plant' in line]) == 1, out
