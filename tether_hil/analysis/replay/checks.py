"""Replay checks on a recorded run: recompute what the nodes did and compare.

A run (:class:`~tether_hil.analysis.replay.record.RunRecord`) is checked with the pure
core:

* controller replay (law mpc: :mod:`~tether_hil.analysis.replay.mpc_replay`): each recorded
  command equals
  :func:`tether_controller.safe.safe_command` of the measured state (``tether/state``) it
  answers, bit for bit (the same code on the same float64 values), under the law built from
  the bag's own law record (:func:`~tether_hil.analysis.replay.record.recorded_law`), so
  that it holds whatever this machine's derivation gives;
* plant replay: each step re-integrated from the recorded true state
  (``tether/state_true``; bags without it: the measured state) and applied tension lands
  on the next true state within ``PLANT_TOLERANCE`` of each state's scale;
* sensor replay: the measured states equal the sensor model of :mod:`tether_sim.faults`
  applied to the true states with the recorded seed, bit for bit (no sensor faults: equal);
* command-path replay: the applied tensions equal the command path (drops, delay,
  scheduled faults, actuator, band) run on the recorded requested tensions, bit for bit;
* continuity: state stamps advance by exactly one plant step (the control period, or
  ``1 / plant_rate``: a physics-rate run is re-integrated and replayed step by step), no
  command answers an unrecorded state (each command carries the stamp of the state it was
  computed from, also from a controller on its own clock), no state is answered twice;
* the run it describes: the planned length (``stop_after_steps``) against the recorded
  one, the law record against a re-derivation from the recorded parameters (equal; or equal
  up to float rounding, ``LAW_RTOL``: a warning naming the bag's platform and this one),
  the first
  state against equilibrium + ``initial_offset``, the mode (lockstep: every state but the
  last answered; realtime: states paced at ``control_period / time_scale`` of wall time),
  and the commands inside the band, clamped exactly where the law clamps;
* profile replay (a bag of ``tether-hil optimal``, whose commands are a stored profile, not
  a law): each command equals its period's tension of the bag's profile record, bit for
  bit, and the profile re-simulated by the plant from the initial state gives the recorded
  true states within ``PLANT_TOLERANCE`` of each state's scale (bit for bit on the machine
  that made the bag; libm's sin/cos may differ in the last bit on another CPU), this
  replaces the controller replay; the law's clamping and decay checks do not apply;
* command integrity: every recorded command is sealed by the run's controller
  (:mod:`tether_rig.pairing`, the recorded ``pairing_token``); the others are counted as
  foreign and kept out of the checks above, and each tension the plant requested
  (``tether/state_true``) is explained by a sealed command answering that state (realtime:
  one held, stamped at most ``command_timeout`` earlier; a bag that records the applied
  command's stamp per step, ``header.frame_id`` of ``tether/state_true``, is held to exactly
  that command) or is the fail-safe nominal tension;
* physics: the applied tension stays in its band; without injected faults or a model
  error (with faults the decay is what is being measured, not a rig check; with a model
  error the prediction is for another system than the plant's), for the centre-manifold law the
  fitted decay of 1/A^2 agrees with the prediction within ``DECAY_RTOL``, and for the
  scheduled law the amplitude runs down at the pace its averaged reduced dynamics predicts
  (:func:`tether_hil.offline.loop.amplitude_clock`: fitted slope of the clock within
  ``DECAY_RTOL`` of 1); linear and rupp have no prediction to hold
  (:mod:`~tether_hil.analysis.replay.physics`);
* parameter changes (``tether/parameter_changes``): each recorded run-time change is
  sealed by the rig's node and one it takes; every check above replays the run with each
  change in force from its state on (:mod:`~tether_hil.analysis.replay.timeline`): the
  law of each span, its own decay prediction, the ``command_timeout`` of each step, the
  last ``stop_after_steps``.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from tether_controller.law import TensionLaw
from tether_controller.safe import safe_command
from tether_hil.analysis.replay.finding import Finding, skip
from tether_hil.analysis.replay.integrity import check_integrity, check_state_integrity
from tether_hil.analysis.replay.law_record import (LAW_RTOL, PARAMETER_KEYS, recorded_law,
                                                   rounding_apart)
from tether_hil.analysis.replay.mpc_replay import check_mpc
from tether_hil.analysis.replay.physics import DECAY_RTOL, check_physics  # noqa: F401
from tether_hil.analysis.replay.record import (EXTERNAL, PhaseProgress, Progress, RunRecord,
                                               configs, load_run, replayable)
from tether_hil.analysis.replay.timeline import Schedule, check_changes, schedule
from tether_hil.bag.format import EDITED_KEY, shorten
from tether_hil.bag.platform import platform_line, platform_record
from tether_rig.errors import ConfigError, TetherHilError
from tether_rig.names import RECORDER_NODE
from tether_sim.faults import FaultInjector
from tether_sim.integrator import ZohIntegrator
from tether_sim.model import STATE_NAMES
from tether_sim.params import PlantConfig
from tether_sim.plant import Plant

PLANT_TOLERANCE = 1e-9  # of each state's scale (1, Omega, 1, Omega, l*, l* Omega)
NO_STATE = 'the run was interrupted before the first state'
PACING_RANGE = (0.5, 2.0)  # realtime: median wall spacing of the states / the planned one


def check_continuity(run: RunRecord, period_ns: int) -> list[Finding]:
    out = []
    steps = np.diff(run.state_stamps_ns)
    bad = np.flatnonzero(steps != period_ns)
    if run.states.shape[0] == 0:
        out.append(Finding('continuity', False, f'no state recorded: {NO_STATE}'))
    elif run.states.shape[0] < 2:
        out.append(Finding('continuity', False, 'fewer than two states recorded'))
    elif bad.size:
        k = int(bad[0])
        kind = ('duplicated' if steps[k] == 0 else 'out of order' if steps[k] < 0
                else 'missing')
        out.append(Finding('continuity', False,
                           f'{bad.size} gap(s) in the state stamps; first at state {k}: '
                           f'{int(run.state_stamps_ns[k])} ns -> '
                           f'{int(run.state_stamps_ns[k + 1])} ns ({kind})'))
    else:
        out.append(Finding('continuity', True,
                           f'{run.states.shape[0]} states, one every {period_ns} ns'))
    known = set(run.state_stamps_ns.tolist())
    orphans = [s for s in run.command_stamps_ns.tolist() if s not in known]
    unique, counts = np.unique(run.command_stamps_ns, return_counts=True)
    twice = unique[counts > 1]
    if orphans or twice.size:
        out.append(Finding('commands', False,
                           f'{len(orphans)} command(s) answer no recorded state'
                           + (f' (first stamp {orphans[0]} ns)' if orphans else '')
                           + f'; {twice.size} state(s) answered more than once'))
    else:
        out.append(Finding('commands', True,
                           f'{run.commands.size} commands, each answering one recorded state'))
    return out


def check_controller(run: RunRecord, laws: Schedule) -> Finding:
    """Each command is the safe command of the law in force for the state it answers, bit
    for bit."""
    index = {int(s): k for k, s in enumerate(run.state_stamps_ns)}
    mismatches = []
    for stamp, tension in zip(run.command_stamps_ns.tolist(), run.commands.tolist()):
        k = index.get(stamp)
        if k is None:
            continue
        expected = safe_command(laws.law_at(stamp), tuple(run.states[k])).tension
        if expected != tension:
            mismatches.append((stamp, tension, float(expected)))
    if mismatches:
        stamp, got, want = mismatches[0]
        return Finding('controller replay', False,
                       f'{len(mismatches)} of {run.commands.size} commands differ from the '
                       f'law; first at {stamp} ns: recorded {got!r} N, law gives {want!r} N')
    spans = len(laws.law_segments())
    return Finding('controller replay', True,
                   f'{run.commands.size} commands recomputed bit for bit from the bag\'s law '
                   'record' + (f' and the {spans - 1} law(s) of its parameter changes, each '
                               'from its step' if spans > 1 else ''))


def state_scale(plant: PlantConfig) -> np.ndarray:
    """Each state's scale, the unit of ``PLANT_TOLERANCE``: (1, Omega, 1, Omega, l*, l* Omega)."""
    sys_ = plant.system
    return np.array([1.0, sys_.orbit_rate, 1.0, sys_.orbit_rate, sys_.nominal_length,
                     sys_.nominal_length * sys_.orbit_rate])


def check_profile(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    """The commands are the profile record's tensions, bit for bit, and the profile
    re-simulated by the plant is the recorded run within ``PLANT_TOLERANCE``."""
    from tether_hil.analysis.optimal import resimulate

    tensions = run.profile.get('tensions_N')
    steps = run.states.shape[0] - 1
    if not isinstance(tensions, list) or len(tensions) != steps or not all(
            isinstance(t, float) and math.isfinite(t) for t in tensions):
        return Finding('profile replay', False, f'the profile record holds no {steps} finite '
                       'tensions (key tensions_N), one per recorded step')
    bad = [(s, t) for s, t in zip(run.command_stamps_ns.tolist(), run.commands.tolist())
           if s % period_ns or not 0 <= s // period_ns < steps
           or tensions[s // period_ns] != t]
    if bad:
        stamp, got = bad[0]
        return Finding('profile replay', False, f'{len(bad)} of {run.commands.size} commands '
                       f'differ from the stored profile; first at {stamp} ns: recorded {got!r} N')
    states = resimulate(plant, np.array(tensions)).states
    with np.errstate(invalid='ignore'):
        deviation = np.max(np.abs(states - run.truth) / state_scale(plant), axis=1)
    deviation[~np.isfinite(deviation)] = math.inf  # a state that is not a number
    worst = int(np.argmax(deviation))
    if deviation[worst] > PLANT_TOLERANCE:
        return Finding('profile replay', False, f'the profile re-simulated by the plant leaves '
                       f'the recorded run: state {worst} lies {deviation[worst]:.3g} (of the '
                       f'state scale) from the recorded one; tolerance {PLANT_TOLERANCE:g}')
    differ = int(np.count_nonzero(np.any(states != run.truth, axis=1)))
    how = 'bit for bit' if differ == 0 else (
        f'{differ} of {states.shape[0]} states differ in the last bits, worst deviation '
        f'{deviation[worst]:.3g} of scale (tolerance {PLANT_TOLERANCE:g}; {platforms(run)})')
    return Finding('profile replay', True, f'{run.commands.size} commands are the stored '
                   f'profile ({run.profile.get("source", "?")}); its re-simulation is the '
                   f'recorded run, {how}')


def check_plant(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    integ = ZohIntegrator(plant.system, period_ns / 1e9)
    scale = state_scale(plant)
    worst, where, checked = 0.0, None, 0
    states = run.truth
    if not np.isfinite(states).all():
        k = int(np.flatnonzero(~np.isfinite(states).all(axis=1))[0])
        return Finding('plant replay', False, f'state {k} ({int(run.state_stamps_ns[k])} ns) '
                       'has no recorded true state')
    for k in range(states.shape[0] - 1):
        if run.state_stamps_ns[k + 1] - run.state_stamps_ns[k] != period_ns:
            continue
        predicted = np.array(integ.step(tuple(states[k]), float(run.applied[k + 1])))
        err = float(np.max(np.abs(predicted - states[k + 1]) / scale))
        checked += 1
        if err > worst:
            worst, where = err, k
    if checked == 0:
        return Finding('plant replay', False, 'no consecutive states to re-integrate')
    if worst > PLANT_TOLERANCE:
        return Finding('plant replay', False,
                       f'step {where} -> {where + 1} lands {worst:.3g} (of the state scale) '
                       f'from the recorded state; tolerance {PLANT_TOLERANCE:g}')
    return Finding('plant replay', True,
                   f'{checked} steps re-integrated, worst deviation {worst:.3g} of scale')


def injector(plant: PlantConfig) -> FaultInjector:
    """A fresh command path and sensor model of ``plant``, as the plant started them."""
    return FaultInjector(plant.faults, plant.step_ns,
                         -plant.system.nominal_tension_magnitude(), plant.limits)


def check_sensor(run: RunRecord, plant: PlantConfig) -> Finding:
    if run.true_states is None:
        if not plant.faults.sensor_faults:
            return skip('sensor replay', 'no tether/state_true recorded')
        return Finding('sensor replay', False, 'not checked: no tether/state_true recorded, '
                       'but sensor faults are configured')
    model = injector(plant)
    bad = [k for k in range(run.states.shape[0])
           if model.measure(tuple(run.true_states[k])) != tuple(run.states[k])]
    what = 'sensor model (seed {})'.format(plant.faults.seed) if plant.faults.sensor_faults \
        else 'true state (no sensor faults)'
    if bad:
        return Finding('sensor replay', False, f'{len(bad)} of {run.states.shape[0]} measured '
                       f'states differ from the {what}; first at state {bad[0]}')
    return Finding('sensor replay', True, f'{run.states.shape[0]} measured states equal the '
                   f'{what} bit for bit')


def check_command_path(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    command_faults = plant.faults.command_faults
    if run.requested is None:
        if not command_faults:
            return skip('command-path replay', 'no tether/state_true recorded')
        return Finding('command-path replay', False, 'not checked: no tether/state_true '
                       'recorded, but command faults are configured')
    if np.any(np.diff(run.state_stamps_ns) != period_ns) or \
            run.state_stamps_ns.size and run.state_stamps_ns[0] != 0:
        return Finding('command-path replay', False, 'not checked: the states do not run '
                       'from t = 0 one period apart (see continuity)')
    path = injector(plant)
    bad = []
    for k in range(run.states.shape[0] - 1):
        if not np.isfinite(run.requested[k + 1]):  # a true state missing (plant replay)
            return Finding('command-path replay', False, f'not checked: no finite requested '
                           f'tension recorded for step {k} (its true state is missing)')
        applied, _, _ = path.command_path(float(run.requested[k + 1]),
                                          int(run.state_stamps_ns[k]))
        if applied != run.applied[k + 1]:
            bad.append(k)
    if bad:
        k = bad[0]
        return Finding('command-path replay', False,
                       f'{len(bad)} applied tension(s) differ from the command path; first '
                       f'over step {k}: recorded {run.applied[k + 1]!r} N')
    counts = ', '.join(f'{n} {e}' for e, n in path.counts.items() if n) or 'no fault events'
    return Finding('command-path replay', True, f'{run.states.shape[0] - 1} applied tensions '
                   f'recomputed bit for bit ({counts})')


def check_length(run: RunRecord, plant: PlantConfig, period_ns: int) -> Finding:
    """The planned length (``stop_after_steps``) against the recorded states."""
    planned = plant.stop_after_steps
    if planned == 0:
        return skip('planned length', 'stop_after_steps is 0 (the run went on until it was '
                    'shut down)')
    orbits = planned * plant.physics_period / plant.system.orbit_period
    last = int(run.state_stamps_ns[-1]) if run.state_stamps_ns.size else None
    if last is None:
        return Finding('planned length', False, f'cut short: {NO_STATE} ({planned} steps '
                       f'planned, {orbits:.4g} orbits)')
    if last != planned * period_ns:
        where = f'the states stop at step {last / period_ns:.6g} (t = {last / 1e9:g} s)'
        return Finding('planned length', False, f'cut short or overrun: {where} of '
                       f'{planned} planned ({orbits:.4g} orbits)')
    return Finding('planned length', True, f'{planned} steps recorded as planned '
                   f'({orbits:.4g} orbits)')


def platforms(run: RunRecord) -> str:
    """The bag's platform and this machine's, in short."""
    return (f'bag made on: {platform_line(run.platform)}; this machine: '
            f'{platform_line(platform_record())}')


def check_law_record(run: RunRecord, law: TensionLaw) -> Finding:
    """The law record against the law derived again from the recorded parameters: equal
    (PASS); equal up to float rounding, ``LAW_RTOL``, with the recorded parameters echoed
    unchanged (WARN: another machine's derivation; both platforms named); else FAIL."""
    record = run.law_record
    if record is None:
        return Finding('law record', False, 'the bag has no law record')
    derived = json.loads(json.dumps(law.summary(), allow_nan=False))
    differ = sorted(k for k in set(derived) | set(record) if derived.get(k) != record.get(k))
    if not differ:
        return Finding('law record', True, f'equals the {law.config.law} law derived from the '
                       'recorded parameters')
    apart = {k: None if k in PARAMETER_KEYS or k not in derived or k not in record
             else rounding_apart(record[k], derived[k]) for k in differ}
    if any(v is None or v > LAW_RTOL for v in apart.values()):
        return Finding('law record', False, f'differs from the law the recorded parameters '
                       f'derive, in {shorten(", ".join(differ))}')
    worst = max(apart, key=apart.get)
    return Finding('law record', True, f'equals the {law.config.law} law derived from the '
                   f'recorded parameters up to float rounding ({len(differ)} field(s) differ, '
                   f'worst {worst} by {apart[worst]:.2g} relative; tolerance {LAW_RTOL:g}), '
                   f'as another machine rounds: {platforms(run)}', warning=True)


def check_start(run: RunRecord, plant: PlantConfig) -> Finding:
    """The first true state is equilibrium + ``initial_offset`` at t = 0, bit for bit."""
    expected = Plant(plant).state
    first = tuple(float(v) for v in run.truth[0])
    if int(run.state_stamps_ns[0]) != 0 or first != expected:
        differ = [f'{n} {got!r} (expected {want!r})' for n, got, want in
                  zip(STATE_NAMES, first, expected) if got != want]
        return Finding('initial offset', False, f'first state at {int(run.state_stamps_ns[0])}'
                       f' ns: {shorten("; ".join(differ) or "stamp not 0")}')
    return Finding('initial offset', True, 'first state = equilibrium + initial_offset, '
                   'bit for bit')


def check_mode(run: RunRecord, plant: PlantConfig) -> Finding:
    """lockstep: every state but the last answered; realtime: wall pacing of the states."""
    if plant.mode == 'lockstep':
        answered = set(run.command_stamps_ns.tolist())
        missing = [k for k, t in enumerate(run.state_stamps_ns[:-1].tolist())
                   if t not in answered]
        if missing:
            return Finding('mode', False, f'lockstep, but {len(missing)} state(s) are '
                           f'unanswered; first: state {missing[0]}')
        return Finding('mode', True, 'lockstep: one command per state')
    if RECORDER_NODE not in run.parameters:
        return skip('mode', f'{plant.mode}: an offline bag (no recorder) has no wall clock')
    sent = run.state_publish_ns
    if sent is None or sent.size < 3 or (sent < 0).any():
        return Finding('mode', False, f'{plant.mode}, but the states carry no send times')
    planned = plant.physics_period / plant.time_scale
    spacing = float(np.median(np.diff(sent))) / 1e9
    low, high = PACING_RANGE
    if not low * planned <= spacing <= high * planned:
        return Finding('mode', False, f'{plant.mode}: states {spacing:.4g} s of wall time '
                       f'apart (median), planned {planned:.4g} s')
    return Finding('mode', True, f'{plant.mode}: states {spacing:.4g} s of wall time apart '
                   f'(median; planned {planned:.4g} s)')


def check_recovered(run: RunRecord) -> Finding:
    mark = run.recovered
    if mark is None:
        return Finding('recovered', True, 'no: the bag is as its writer closed it')
    if mark.get(EDITED_KEY):
        return Finding('recovered', False, 'repaired by tether-hil bag recover from a bag '
                       f'found {shorten(mark[EDITED_KEY])}')
    return Finding('recovered', True, 'repaired by tether-hil bag recover ('
                   f'{shorten(mark.get("messages_kept", "?"), 20)} messages kept, '
                   f'{shorten(mark.get("bytes_dropped", "?"), 20)} bytes dropped): the run\'s '
                   'end may be missing', warning=True)


def check_run(run: RunRecord, progress: Optional[Progress] = None) -> list[Finding]:
    """All replay checks (``progress(done, total)`` per check); a parameter set that does
    not configure the rig is a failed check, not an error."""
    try:
        plant, law = configs(run)
    except TetherHilError as err:
        return [check_recovered(run), Finding('parameters', False, shorten(str(err)))]
    period_ns = plant.step_ns  # the control period, or 1 / plant_rate
    replayed, unusable = law, ''  # the law of the bag's law record (see recorded_law)
    if run.profile is None and replayable(run):
        try:
            replayed = recorded_law(run.law_record, law)
        except ConfigError as err:
            unusable = str(err)
    try:
        laws = schedule(run, plant, replayed)
    except ConfigError as err:
        return [check_recovered(run), Finding('parameter changes', False, shorten(str(err)))]
    findings = [check_recovered(run), check_length(run, laws.final_plant, period_ns)]
    findings += check_continuity(run, period_ns)
    if run.states.shape[0] < 2:
        return findings
    checks: list[Callable[[], Any]] = [
        lambda: (check_law_record(run, law) if replayable(run)
                 else skip('law record', EXTERNAL)), lambda: check_start(run, plant),
        lambda: check_changes(run, period_ns),
        lambda: check_mode(run, plant), lambda: check_integrity(run, plant, period_ns, laws),
        lambda: check_state_integrity(run),
        lambda: (check_profile(run, plant, period_ns) if run.profile is not None
                 else skip('controller replay', EXTERNAL) if not replayable(run)
                 else check_mpc(run, replayed, plant.mode) if law.config.law == 'mpc'
                 and not unusable
                 else check_controller(run, laws) if not unusable
                 else Finding('controller replay', False, f'not checked: {unusable}')),
        lambda: check_plant(run, plant, period_ns), lambda: check_sensor(run, plant),
        lambda: check_command_path(run, plant, period_ns),
        lambda: check_physics(run, plant, laws)]
    for k, check in enumerate(checks):
        if progress is not None:
            progress(k, len(checks))
        found = check()
        findings += found if isinstance(found, list) else [found]
    if progress is not None:
        progress(len(checks), len(checks))
    return findings


@dataclass(frozen=True)
class CheckReport:
    """What ``tether-hil bag check`` reports: the findings, and whether all hold."""

    directory: Path
    findings: list[Finding] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.findings)

    def counts(self) -> dict[str, int]:
        statuses = [f.status for f in self.findings]
        return {s.lower(): statuses.count(s) for s in ('PASS', 'FAIL', 'SKIP', 'WARN')}

    def summary_line(self) -> str:
        c = self.counts()
        return (f'{c["pass"]} passed, {c["fail"]} failed, {c["skip"]} skipped, '
                f'{c["warn"]} warning(s)')

    def as_dict(self) -> dict[str, Any]:
        """Typed, JSON-ready: path, ok, counts, findings (check, status, ok, detail)."""
        return {'path': str(self.directory), 'ok': self.ok, 'counts': self.counts(),
                'findings': [f.as_dict() for f in self.findings]}


def check_bag(directory: str | Path, progress: Optional[PhaseProgress] = None) -> CheckReport:
    """Read the bag at ``directory`` and run every check. ``progress(label, unit)`` gives
    a progress callback per phase (reading, decoding, checks), or None."""
    run = load_run(directory, progress)
    return CheckReport(Path(directory), check_run(
        run, None if progress is None else progress('checking', 'checks')))
