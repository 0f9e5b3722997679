"""The controller replay of law mpc (:mod:`tether_controller.law.mpc`), whose commands
depend on the plan it made from earlier states, not on the state alone.

Lockstep bags: one :class:`~tether_controller.law.mpc.MpcPlanner` of the bag's law runs
over the recorded measured states in order, each re-plan re-solved from the recorded state
(the first search included), and every recorded command must equal its answer bit for bit
(IPOPT single-threaded with MUMPS gives the same iterates from the same inputs on one
machine). The replay re-solves every re-plan of the run, so it costs what the run's solves
cost (``BENCHMARKS.md``); no re-plan can be checked alone, as each starts from the plan
before it. Realtime bags are not replayed: a solve takes effect at the tick it finishes,
which the bag does not record, so the commands are checked against the band and the plant
replay only (a skip says so).
"""
from __future__ import annotations

from tether_controller.law import TensionLaw
from tether_controller.law.mpc import MpcPlanner
from tether_hil.analysis.replay.finding import Finding, skip
from tether_hil.analysis.replay.record import RunRecord


def check_mpc(run: RunRecord, law: TensionLaw, mode: str) -> Finding:
    """Each command of a lockstep law-mpc run is the planner's answer, bit for bit."""
    if mode == 'realtime':
        return skip('controller replay', 'law mpc in realtime mode: a plan takes effect at '
                    'the tick its solve finishes, which the bag does not record')
    planner = MpcPlanner(law)
    recorded = dict(zip(run.command_stamps_ns.tolist(), run.commands.tolist()))
    mismatches = []
    for stamp, state in zip(run.state_stamps_ns.tolist(), run.states.tolist()):
        if stamp not in recorded:
            continue  # (the last state) a state no command answers starts no solve
        expected = planner.command(stamp, tuple(state)).tension
        if expected != recorded[stamp]:
            mismatches.append((stamp, recorded[stamp], expected))
    stats = planner.stats
    if mismatches:
        stamp, got, want = mismatches[0]
        return Finding('controller replay', False,
                       f'{len(mismatches)} of {len(recorded)} commands differ from law mpc\'s '
                       f'replayed plans; first at {stamp} ns: recorded {got!r} N, the replay '
                       f'gives {want!r} N')
    return Finding('controller replay', True,
                   f'{len(recorded)} commands recomputed bit for bit by law mpc\'s planner '
                   f'({stats.plans} plans re-solved from the recorded states, '
                   f'{stats.rejected} rejected as in the run)')
