"""The physics checks of a recorded run: the tension band (with the law's clamping) and the
decay of the libration against the law's prediction, per span of one law when the run
changed the law's parameters (:class:`~tether_hil.analysis.replay.timeline.Schedule`);
see :mod:`tether_hil.analysis.replay.checks`."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from tether_controller.law import TensionLaw
from tether_controller.params import MANIFOLD_LAWS
from tether_controller.safe import safe_command
from tether_hil.analysis.replay.finding import Finding, skip
from tether_hil.analysis.replay.record import EXTERNAL, RunRecord, replayable
from tether_hil.analysis.replay.timeline import Schedule
from tether_hil.offline.loop import steps_for_orbits
from tether_hil.offline.metrics import amplitude, fitted_decay_per_orbit, fitted_over_predicted
from tether_sim.model import model_error, model_error_text
from tether_sim.params import PlantConfig

DECAY_RTOL = 0.10  # fitted vs predicted slope of 1/A^2
MIN_DECAY_ORBITS = 2.0  # shorter runs are too short to fit a slope


def steps_recorded(run: RunRecord, plant: PlantConfig) -> int:
    """Plant steps between the first and the last recorded state."""
    return round((run.state_stamps_ns[-1] - run.state_stamps_ns[0]) / plant.step_ns)


def check_band(run: RunRecord, plant: PlantConfig, laws: Schedule) -> Finding:
    """Applied tensions and commands inside the band; the commands at a band limit are
    exactly those the law in force clamps (``run`` has at least two states)."""
    lim = plant.limits
    band = f'[{lim.tension_min:g}, {lim.tension_max:g}] N'
    applied = -run.applied[1:]  # the first state has no step behind it
    if not np.isfinite(applied).all() or applied.min() < lim.tension_min \
            or applied.max() > lim.tension_max:
        return Finding('tension limits', False, f'applied tension {applied.min():.6g}..'
                       f'{applied.max():.6g} N leaves {band}')
    pulls = -run.commands
    outside = np.flatnonzero(~((pulls >= lim.tension_min) & (pulls <= lim.tension_max)))
    if outside.size:
        return Finding('tension limits', False, f'{outside.size} command(s) outside {band}; '
                       f'first {run.commands[outside[0]]!r} N')
    mpc = any(law.config.law == 'mpc' for _, _, law in laws.law_segments())
    if run.profile is not None or not replayable(run) or mpc:
        what = ('a stored profile' if run.profile is not None else 'law mpc\'s plans' if
                replayable(run) else 'an external controller\'s')
        return Finding('tension limits', True, f'{applied.min():.4g}..{applied.max():.4g} N '
                       f'within {band}; the commands are {what} (no law clamps)')
    index = {int(t): k for k, t in enumerate(run.state_stamps_ns)}
    clamped = sum(safe_command(laws.law_at(int(t)), tuple(run.states[index[int(t)]])).clamped
                  for t in run.command_stamps_ns if int(t) in index)
    at_limit = int(np.count_nonzero((pulls == lim.tension_min) | (pulls == lim.tension_max)))
    if at_limit != clamped:
        return Finding('tension limits', False, f'{at_limit} command(s) at a band limit, but '
                       f'the law clamps {clamped} of the recorded states')
    return Finding('tension limits', True, f'{applied.min():.4g}..{applied.max():.4g} N '
                   f'within {band}; {clamped} command(s) clamped, as the law clamps them')


def check_physics(run: RunRecord, plant: PlantConfig, laws: Schedule) -> list[Finding]:
    return [check_band(run, plant, laws), check_decay(run, plant, laws)]


def check_decay(run: RunRecord, plant: PlantConfig, laws: Schedule) -> Finding:
    """:func:`decay` of the run, or of each span of one law, each against its own
    prediction: FAIL if one fails, SKIP if every one is skipped."""
    spans = laws.law_segments()
    if len(spans) == 1:
        return decay(run, plant, spans[0][2])
    stamps = run.state_stamps_ns
    parts, found = [], []
    for start, end, law in spans:
        keep = (stamps >= start) & (stamps < (np.iinfo(np.int64).max if end is None else end))
        first, last = start // plant.step_ns, None if end is None else end // plant.step_ns
        where = f'steps {first}..{"end" if last is None else last}'
        if np.count_nonzero(keep) < 2:
            finding = skip('decay', 'fewer than two states')
        else:
            finding = decay(replace(run, state_stamps_ns=stamps[keep], states=run.states[keep],
                                    true_states=None if run.true_states is None
                                    else run.true_states[keep]), plant, law)
        found.append(finding)
        parts.append(f'{where} ({law.config.law}, predicted '
                     f'{law.predicted_decay_per_orbit:.4g}): {finding.status} {finding.detail}')
    return Finding('decay', all(f.ok for f in found), f'{len(spans)} spans of one law: '
                   + '; '.join(parts), skipped=all(f.skipped for f in found))


def decay(run: RunRecord, plant: PlantConfig, law: TensionLaw) -> Finding:
    """The fitted decay of ``run`` against ``law``'s prediction, or SKIP with the reason."""
    orbits = (run.state_stamps_ns[-1] - run.state_stamps_ns[0]) / 1e9 / plant.system.orbit_period
    if run.profile is not None:
        return skip('decay', 'the commands are a stored profile, not the law')
    elif not replayable(run):
        return skip('decay', EXTERNAL)
    elif law.pump is not None or law.config.law == 'mpc':
        return skip('decay', f'law {law.config.law}: no averaged decay rate to hold it '
                    'to (its bang-bang saturates the band)')
    elif law.config.law not in MANIFOLD_LAWS:
        return Finding('decay', True, f'not checked for the {law.config.law} law: a '
                       'baseline, whose slow decay (predicted '
                       f'{law.predicted_decay_per_orbit:.3g} rad^-2/orbit) the check does '
                       'not hold it to', skipped=True)
    elif model_error(plant.system, law.system):
        return skip('decay', 'model error: the plant\'s truth has '
                    f'{model_error_text(model_error(plant.system, law.system))} of the '
                    'controller\'s model, the system its prediction is for')
    elif plant.faults.active():
        return skip('decay', 'faults injected (' + '; '.join(plant.faults.active()) + ')')
    elif steps_recorded(run, plant) < steps_for_orbits(plant, MIN_DECAY_ORBITS):
        return skip('decay', f'{steps_recorded(run, plant)} steps ({orbits:.4g} orbits) '
                    f'recorded, fewer than the {steps_for_orbits(plant, MIN_DECAY_ORBITS)} '
                    f'of {MIN_DECAY_ORBITS:g} orbits')
    elif not np.any(amplitude(run.truth, law.a1) > 0.0):
        return skip('decay', 'no libration to decay: the amplitude is 0 throughout (a run '
                    'from the equilibrium, initial_offset zero)')
    elif law.schedule is None:
        fitted = fitted_decay_per_orbit(run.state_stamps_ns - run.state_stamps_ns[0],
                                        run.truth, law.a1, plant.system.orbit_period)
        predicted = law.predicted_decay_per_orbit
        ok = abs(fitted - predicted) <= DECAY_RTOL * abs(predicted)
        return Finding('decay', ok, f'fitted {fitted:.4g} vs predicted {predicted:.4g} '
                       f'rad^-2/orbit (tolerance {DECAY_RTOL:.0%})')
    else:
        ratio = fitted_over_predicted(run.state_stamps_ns - run.state_stamps_ns[0],
                                      run.truth, law)
        if ratio is None:
            return skip('decay', 'the schedule predicts no decay (lambda >= 0 at n_bar = '
                        '0) over part of the recorded amplitudes')
        else:
            return Finding('decay', abs(ratio - 1.0) <= DECAY_RTOL,
                           f'amplitude clock runs at {ratio:.4f} x the scheduled '
                           f'prediction (tolerance {DECAY_RTOL:.0%})')
