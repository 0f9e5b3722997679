"""Command integrity: the recorded commands are the run's controller's, the plant's own
count of the foreign ones it refused is not more than the bag holds, and each tension the
plant requested is explained; state integrity: the recorded states are the plant's (see
:mod:`tether_hil.analysis.replay.checks`)."""
from __future__ import annotations

import numpy as np

from tether_hil.analysis.replay.finding import Finding, skip
from tether_hil.analysis.replay.record import NOT_NAMED, RunRecord
from tether_hil.analysis.replay.timeline import Schedule
from tether_rig.names import NO_COMMAND
from tether_sim.params import PlantConfig


def check_integrity(run: RunRecord, plant: PlantConfig, period_ns: int, laws: Schedule
                    ) -> list[Finding]:
    """No foreign command recorded; each requested tension explained (module docstring)."""
    refused = run.plant_refusals
    if run.seal_off:
        out = [skip('command integrity', 'seal off (command_seal: off, the open bench: '
                    'commands from any publisher are obeyed and recorded as the '
                    'controller\'s)')]
    elif not run.sealed:
        out = [skip('command integrity', 'the bag records no pairing_token (recorded before '
                    'commands were sealed); every recorded command is taken as the '
                    'controller\'s')]
    elif refused is not None and refused > run.refusable_commands:
        out = [Finding('command integrity', False,
                       f'the plant refused {refused} foreign command(s) (its last sealed '
                       f'/diagnostics status), but the bag holds {run.foreign_commands} '
                       'unsealed' + (f' and {run.refusable_commands - run.foreign_commands} '
                                     'of a second controller instance'
                                     if run.refusable_commands > run.foreign_commands else '')
                       + ': commands are missing from the bag')]
    elif run.foreign_commands:
        out = [Finding('command integrity', False,
                       f'{run.foreign_commands} recorded command(s) not sealed by the run\'s '
                       f'controller (a foreign publisher on the command topic); first: '
                       f'{run.first_foreign}')]
    else:
        out = [Finding('command integrity', True, f'{run.commands.size} commands, all sealed '
                       'by the run\'s controller')]
    return out + [check_explained(run, plant, laws)]


def timeout_ns(laws: Schedule, stamp_ns: int) -> int:
    """Realtime: the ``command_timeout`` [ns] in force at the state stamped ``stamp_ns``."""
    return round(laws.plant_at(stamp_ns).command_timeout * 1e9)


def check_state_integrity(run: RunRecord) -> Finding:
    """No recorded state (either state topic) that the plant did not seal."""
    if not run.states_sealed:
        return skip('state integrity', 'the bag\'s states carry no seal (recorded before '
                    'states were sealed, or without a pairing_token): every recorded state '
                    'is taken as the plant\'s')
    if run.foreign_states:
        counts = ', '.join(f'{n} on {topic}' for topic, n in sorted(run.foreign_states.items()))
        return Finding('state integrity', False,
                       f'{sum(run.foreign_states.values())} recorded state(s) not sealed by '
                       f'the plant (a foreign publisher on the state topic; not used as the '
                       f'plant\'s): {counts}; first: {run.first_foreign_state}')
    return Finding('state integrity', True, f'{run.states.shape[0]} states, all sealed by '
                   'the plant')


def check_explained(run: RunRecord, plant: PlantConfig, laws: Schedule) -> Finding:
    """Each requested tension is a controller command for its state, or the fail-safe."""
    if run.requested is None:
        if not run.sealed:
            return skip('tensions explained', 'no tether/state_true recorded')
        return Finding('tensions explained', False, 'not checked: no tether/state_true recorded')
    nominal = -plant.system.nominal_tension_magnitude()
    lockstep = plant.mode == 'lockstep'
    if run.applied_stamps is not None:
        return check_applied(run, nominal, laws)
    by_stamp: dict[int, set[float]] = {}
    for stamp, tension in zip(run.command_stamps_ns.tolist(), run.commands.tolist()):
        by_stamp.setdefault(stamp, set()).add(tension)
    stamps = np.array(sorted(by_stamp), dtype=np.int64)
    unexplained, fail_safe = [], 0
    for k in range(run.states.shape[0] - 1):
        wanted = float(run.requested[k + 1])
        stamp = int(run.state_stamps_ns[k])
        window = 0 if lockstep else timeout_ns(laws, stamp)
        lo = np.searchsorted(stamps, stamp - window, side='left')
        hi = np.searchsorted(stamps, stamp, side='right')
        if any(wanted in by_stamp[int(s)] for s in stamps[lo:hi]):
            continue
        if wanted == nominal:
            fail_safe += 1
            continue
        unexplained.append(k)
    if unexplained:
        k = unexplained[0]
        return Finding('tensions explained', False,
                       f'{len(unexplained)} requested tension(s) match no recorded command of '
                       f'the controller; first over step {k} (t = '
                       f'{int(run.state_stamps_ns[k]) / 1e9:g} s): requested '
                       f'{float(run.requested[k + 1])!r} N')
    return Finding('tensions explained', True,
                   f'{run.states.shape[0] - 1} requested tensions: each a controller command '
                   f'for its state or the fail-safe nominal tension ({fail_safe} fail-safe)')


def check_applied(run: RunRecord, nominal: float, laws: Schedule) -> Finding:
    """Each step's requested tension is the command the plant names for it (recorded,
    sealed, not ahead of the step, at most the ``command_timeout`` in force old), or none
    and the nominal tension: before the first command, or fail-safe, which holds only once
    the last command the plant applied is older than that timeout (the plant keeps the
    newest command it accepted, so it held at least that one). WARN when fail-safe steps
    ran under a timeout shorter than one plant step (every late answer is then refused)."""
    by_stamp = dict(zip(run.command_stamps_ns.tolist(), run.commands.tolist()))
    wrong: list[tuple[int, str]] = []
    held = fail_safe = 0
    short: list[int] = []  # fail-safe steps under a timeout below one plant step
    last = None  # stamp of the last command applied so far
    for k in range(run.states.shape[0] - 1):
        wanted, source = float(run.requested[k + 1]), int(run.applied_stamps[k + 1])
        start = int(run.state_stamps_ns[k])
        window_ns = timeout_ns(laws, start)
        if source == NOT_NAMED:
            wrong.append((k, 'the state names no applied command'))
        elif source == NO_COMMAND:
            fail_safe += 1
            if window_ns < laws.plant_at(start).step_ns:
                short.append(k)
            if wanted != nominal:
                wrong.append((k, f'requested {wanted!r} N without a command'))
            elif last is not None and start - last <= window_ns:
                wrong.append((k, f'the nominal tension (fail-safe), but the command of '
                              f'{last} ns it held is within the command_timeout '
                              f'{window_ns / 1e9:g} s in force (a changed timeout the bag '
                              'does not record?)'))
        elif source not in by_stamp:
            wrong.append((k, f'the applied command ({source} ns) is not recorded'))
        elif not start - window_ns <= source <= start:
            wrong.append((k, f'the applied command ({source} ns) is not held at {start} ns'))
        elif by_stamp[source] != wanted:
            wrong.append((k, f'requested {wanted!r} N, the applied command ({source} ns) '
                          f'says {by_stamp[source]!r} N'))
        else:
            held += 1
        if source >= 0:
            last = source if last is None else max(last, source)
    if wrong:
        k, why = wrong[0]
        return Finding('tensions explained', False,
                       f'{len(wrong)} step(s) not explained by the command they name; first '
                       f'over step {k} (t = {int(run.state_stamps_ns[k]) / 1e9:g} s): {why}')
    used = len(set(run.applied_stamps[run.applied_stamps >= 0].tolist()))
    detail = (f'{run.states.shape[0] - 1} steps: {held} under the recorded command they name '
              f'({used} distinct commands), {fail_safe} under the nominal tension without one')
    if short:
        start = int(run.state_stamps_ns[short[0]])
        detail += (f'; {len(short)} of them fail-safe under a command_timeout '
                   f'({timeout_ns(laws, start) / 1e9:g} s at step {short[0]}) shorter than one '
                   f'plant step ({laws.plant_at(start).step_ns / 1e9:g} s): every answer later '
                   'than its own step was refused')
    return Finding('tensions explained', True, detail, warning=bool(short))
