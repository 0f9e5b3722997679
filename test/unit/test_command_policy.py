"""The plant's command acceptance, pairing and realtime hold, without DDS."""
from __future__ import annotations

import math

import pytest

from tether_rig import pairing
from tether_sim.command_policy import (REPAIR_AFTER_S, Command, CommandGate, RealtimeHold,
                                       Verdict, lockstep_fail_safe_due)

TOKEN = 'run-0123456789abcdef'
PERIOD = 5_000_000_000
A, B = 'aaaa0001', 'bbbb0002'


def sealed(stamp: int, tension: float, instance: str = A, token: str = TOKEN) -> Command:
    return Command(stamp, tension, pairing.seal(token, instance, stamp, tension))


def test_seal_verifies_only_what_was_sealed():
    frame = pairing.seal(TOKEN, A, PERIOD, -40.0)
    assert pairing.sealed_by(TOKEN, frame, PERIOD, -40.0) == A
    assert pairing.sealed_by(TOKEN, frame, PERIOD, -41.0) is None  # another tension
    assert pairing.sealed_by(TOKEN, frame, 2 * PERIOD, -40.0) is None  # another stamp
    assert pairing.sealed_by('run-other', frame, PERIOD, -40.0) is None  # another run
    forged = B + frame[len(A):]  # another instance claiming the same MAC
    assert pairing.sealed_by(TOKEN, forged, PERIOD, -40.0) is None
    for frame_id in ('', 'map', A, A + ':', frame + '0', ':' + frame):
        assert pairing.sealed_by(TOKEN, frame_id, PERIOD, -40.0) is None, frame_id
    assert pairing.sealed_by(TOKEN, frame, 2**70, -40.0) is None  # beyond int64
    assert pairing.new_instance() != pairing.new_instance()
    token = pairing.new_token()
    assert token != pairing.new_token() and not token[0].isdigit()


def test_lockstep_gate_judges_each_kind():
    gate = CommandGate(TOKEN, lockstep=True)
    assert gate.judge(None, 0, 0.0) is Verdict.BAD
    assert gate.judge(sealed(0, -40.0), None, 0.0) is Verdict.STALE  # no state published yet
    assert gate.judge(Command(0, -1e6, ''), 0, 0.0) is Verdict.FOREIGN  # unsealed rogue
    assert gate.judge(Command(0, math.nan, ''), 0, 0.0) is Verdict.FOREIGN  # a NaN flood
    assert gate.judge(Command(0, math.nan, pairing.seal(TOKEN, A, 0, math.nan)), 0, 0.0) \
        is Verdict.NON_FINITE
    assert gate.judge(sealed(0, -40.0, token='run-old'), 0, 0.0) is Verdict.FOREIGN
    assert gate.judge(sealed(PERIOD, -40.0), 0, 0.0) is Verdict.STALE  # ahead of the plant
    assert gate.judge(sealed(0, -40.0), 0, 0.0) is Verdict.ACCEPTED
    assert gate.judge(sealed(0, -40.0), PERIOD, 0.1) is Verdict.DUPLICATE  # re-sent state
    assert gate.judge(sealed(PERIOD, -41.0), PERIOD, 0.2) is Verdict.ACCEPTED
    assert gate.count(Verdict.FOREIGN) == 3 and gate.count(Verdict.ACCEPTED) == 2
    assert gate.instance == A


def test_realtime_gate_accepts_newer_commands_not_ahead():
    gate = CommandGate(TOKEN, lockstep=False)
    assert gate.judge(sealed(PERIOD, -40.0), 3 * PERIOD, 0.0) is Verdict.ACCEPTED  # late
    assert gate.judge(sealed(0, -40.0), 3 * PERIOD, 0.0) is Verdict.STALE  # older than held
    assert gate.judge(sealed(PERIOD, -40.0), 3 * PERIOD, 0.0) is Verdict.DUPLICATE
    assert gate.judge(sealed(4 * PERIOD, -40.0), 3 * PERIOD, 0.0) is Verdict.STALE  # ahead
    assert gate.judge(sealed(3 * PERIOD, -40.0), 3 * PERIOD, 0.0) is Verdict.ACCEPTED


def test_second_controller_is_foreign_while_the_paired_one_answers():
    gate = CommandGate(TOKEN, lockstep=True)
    gate.published(10.0)
    assert gate.judge(sealed(0, -40.0, A), 0, 10.001) is Verdict.ACCEPTED
    gate.published(10.002)
    assert gate.judge(sealed(PERIOD, -40.0, B), PERIOD, 10.003) is Verdict.FOREIGN
    assert gate.judge(sealed(PERIOD, -40.0, A), PERIOD, 10.004) is Verdict.ACCEPTED
    # A quiet for longer than the re-pairing time, but owing nothing: still paired
    assert gate.judge(sealed(2 * PERIOD, -40.0, B), 2 * PERIOD, 99.0) is Verdict.FOREIGN
    assert gate.instance == A and gate.repaired == 0


def test_a_restarted_controller_takes_over_once_the_old_one_owes_an_answer():
    gate = CommandGate(TOKEN, lockstep=False)
    gate.published(0.0)
    assert gate.judge(sealed(0, -40.0, A), 0, 0.001) is Verdict.ACCEPTED
    gate.published(0.25)  # A dies: this state and the next go unanswered
    gate.published(0.5)
    owed = 0.25 + REPAIR_AFTER_S  # (binary fractions: exact sums)
    assert gate.judge(sealed(PERIOD, -40.0, B), 2 * PERIOD, owed - 0.01) is Verdict.FOREIGN
    assert gate.judge(sealed(2 * PERIOD, -40.0, B), 2 * PERIOD, owed) is Verdict.ACCEPTED
    assert (gate.instance, gate.repaired) == (B, 1)
    gate.published(owed + 0.02)
    assert gate.judge(sealed(3 * PERIOD, -40.0, A), 3 * PERIOD, owed + 0.03) \
        is Verdict.FOREIGN  # the old instance is now the stranger


def test_realtime_hold_and_fail_safe():
    nominal = -39.9
    hold = RealtimeHold(nominal, timeout_ns=6 * PERIOD)
    assert hold.decide(0) == (nominal, False)  # nothing yet: nominal, not a fault
    assert hold.decide(7 * PERIOD) == (nominal, True)  # nothing for longer than the timeout
    hold.hold(7 * PERIOD, -50.0)
    assert hold.answered(7 * PERIOD) and not hold.answered(8 * PERIOD)
    assert hold.decide(8 * PERIOD) == (-50.0, False)  # held over a late answer
    assert hold.decide(13 * PERIOD) == (-50.0, False)  # exactly at the timeout: still held
    assert hold.decide(14 * PERIOD) == (nominal, True)


@pytest.mark.parametrize('came, timeout, waited, due', [
    (False, 10.0, 99.0, False),  # before the first command the plant always waits
    (True, 0.0, 99.0, False),  # 0: wait forever
    (True, 10.0, 9.99, False),
    (True, 10.0, 10.0, True),
])
def test_lockstep_fail_safe_due(came, timeout, waited, due):
    assert lockstep_fail_safe_due(came, timeout, waited) is due


def test_with_the_seal_off_the_gate_obeys_any_publisher():
    gate = CommandGate(TOKEN, lockstep=True, sealed=False)
    assert gate.judge(Command(0, -40.0, ''), 0, 0.0) is Verdict.ACCEPTED  # no seal at all
    assert gate.judge(Command(PERIOD, -41.0, 'anything'), PERIOD, 0.1) is Verdict.ACCEPTED
    assert gate.judge(sealed(2 * PERIOD, -39.0, B, 'run-other'), 2 * PERIOD, 0.2) \
        is Verdict.ACCEPTED  # another token, another instance: no pairing to break
    assert gate.judge(Command(2 * PERIOD, -39.0, ''), 2 * PERIOD, 0.3) is Verdict.DUPLICATE
    assert gate.judge(Command(3 * PERIOD, math.nan, ''), 3 * PERIOD, 0.4) \
        is Verdict.NON_FINITE  # still never obeyed
    assert gate.count(Verdict.FOREIGN) == 0 and gate.instance is None
    required = CommandGate(TOKEN, lockstep=True)  # the default: the seal is required
    assert required.judge(Command(0, -40.0, ''), 0, 0.0) is Verdict.FOREIGN
