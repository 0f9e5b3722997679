"""A guess that fails never ends ``tether-hil optimal`` or ``compare`` (issue 24): a guess whose
rollout leaves the model's domain (``math domain error`` in tether_sim/model.py, an
UnphysicalStateError) is reported and skipped, and compare keeps the optimum of the guesses
that converged and says how many did. On generated configurations across the issue's ranges
(altitude 300-1,000 km, length 5-50 km, mass 100-1,000 kg, bands 0-40 N to 0-400 N), with a
cheap energy solve (a few hundredths of an orbit, 2 guesses) so that the test stays short;
the failing guess is forced (a full solve that fails by itself takes minutes)."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from tether_hil.analysis import compare
from tether_hil.analysis.optimal import OptimalSettings, Transcription, time_optimal
from tether_hil.offline.cases import scaled_plant
from tether_sim.integrator import UnphysicalStateError
from tether_sim.params import load_plant_config

BASE = load_plant_config(Path(__file__).resolve().parents[2] / 'config' / 'default.yaml')
CHEAP = OptimalSettings(objective='energy', horizon_orbits=0.03, target_deg=9.95,
                        terminal_in_plane=False, hold_orbits=0.0,  # the reach alone
                        guesses=2)  # nominal, bang-bang 0 deg
CASES = {  # altitude [m], l* [m], m [kg], band top [N] (the band starts at 0 N)
    '300 km, 5 km, 100 kg, 0-40 N': (300e3, 5e3, 100.0, 40.0),
    '1000 km, 50 km, 1000 kg, 0-400 N': (1000e3, 50e3, 1000.0, 400.0),
    '650 km, 20 km, 500 kg, 0-100 N': (650e3, 20e3, 500.0, 100.0),
    '300 km, 50 km, 1000 kg, 0-400 N': (300e3, 50e3, 1000.0, 400.0),
    '1000 km, 5 km, 100 kg, 0-40 N': (1000e3, 5e3, 100.0, 40.0),
}


def generated(altitude: float, length: float, mass: float, top: float):
    """A generated configuration at a 10 deg out-of-plane offset, band 0..top N."""
    nominal = scaled_plant(BASE, altitude, length, mass, math.radians(10.0))
    t_star = nominal.system.nominal_tension_magnitude()
    return scaled_plant(BASE, altitude, length, mass, math.radians(10.0),
                        band=(0.0, top / t_star))


def failing_rollout(error: Exception):
    """Transcription.rollout that raises ``error`` for every profile but the nominal tension
    (the bang-bang and random guesses; the nominal guess rolls out)."""
    rollout = Transcription.rollout

    def patched(self, tensions: np.ndarray) -> np.ndarray:
        if np.any(tensions != self.nominal):
            raise error
        return rollout(self, tensions)
    return patched


@pytest.mark.parametrize('error', [ValueError('math domain error'),
                                   UnphysicalStateError('phi left (-90, 90) deg')],
                         ids=['math domain error', 'UnphysicalStateError'])
@pytest.mark.parametrize('case', CASES.values(), ids=CASES.keys())
def test_a_guess_that_fails_is_reported_and_skipped(monkeypatch, case, error):
    monkeypatch.setattr(Transcription, 'rollout', failing_rollout(error))
    lines: list[str] = []
    result = time_optimal(generated(*case), CHEAP, lines.append)
    failed = [g for g in result.spread if g.label == 'guess bang-bang 0 deg']
    assert failed and failed[0].status == f'failed: {type(error).__name__}: {error}'
    assert not failed[0].feasible
    assert any(line.startswith('guess bang-bang 0 deg: ') and line.endswith('; skipped')
               for line in lines), lines
    summary = result.summary()
    assert summary['guesses'] == 2 and summary['guesses_converged'] == 1
    assert result.best.label == 'guess nominal' and result.claim_met


def test_compare_keeps_the_optimum_of_the_guesses_that_converged(monkeypatch):
    solve = Transcription.solve

    def no_convergence(self, label, tensions, nodes=None, energy=False):
        sol = solve(self, label, tensions, nodes, energy)
        if label.startswith('guess bang-bang'):
            return dataclasses.replace(sol, status='Maximum_Iterations_Exceeded',
                                       feasible=False)
        return sol
    monkeypatch.setattr(Transcription, 'solve', no_convergence)
    monkeypatch.setattr(compare, 'TARGET', CHEAP)  # a cheap anchor, not minutes of solves
    run = compare.optimal_run(generated(*CASES['650 km, 20 km, 500 kg, 0-100 N']), 2)
    assert run.row['guesses'] == 2 and run.row['guesses_converged'] == 1
    assert run.row['law'] == compare.OPTIMAL and run.row['orbits_to_target'] is not None
