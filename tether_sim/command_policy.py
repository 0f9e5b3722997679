"""What the plant does with a tension command, and what it holds in realtime (no ROS).

The plant node only wires these to its subscription and timers
(:class:`tether_sim.node.PlantNode`); ``test/unit/test_command_policy.py`` tests them
without DDS.

:class:`CommandGate` judges each command message, in this order:

``bad``
    not laid out as a command (names, effort count); nothing in it can be attributed;
``foreign``
    not sealed by the paired controller (:mod:`tether_rig.pairing`): no or another seal,
    another token, another controller instance while the paired one is alive. A rogue's
    NaN is foreign, since nobody sealed it;
``non_finite``
    sealed, but the tension is not finite (the rig's controller never sends one);
``stale``
    before the first state, or for a stamp the plant cannot use (lockstep: not the current
    state's; realtime: older than the held command or ahead of the plant);
``duplicate``
    the stamp of the last accepted command again (an answer to a re-sent state);
``accepted``
    lockstep: the answer to the current state; realtime: newer than the held one.

With ``command_seal: off`` (``sealed`` false) no command is foreign: the open bench obeys
any publisher, and the run counts the publishers on the topic instead.

Pairing: the plant pairs with the first controller instance whose seal verifies. Another
sealed instance is refused while the paired one answers, and taken over once the paired one
owes an answer for ``repair_after_s`` of wall time: a state has been published (its first
publication, :meth:`CommandGate.published`) since its last command, that long ago. A
restarted controller thus takes over as soon as it answers (the old one has owed answers
since it died), while a second controller next to a live one is refused.

:class:`RealtimeHold` is the realtime zero-order hold with its fail-safe: the latest
accepted command, or the nominal tension before any or once the held one is older than
``command_timeout`` (simulation time, measured from the state the next step starts from).
"""
from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Optional

from tether_rig import pairing

REPAIR_AFTER_S = 1.0  # [s] wall time the paired controller may owe an answer before it is
# replaced: longer than a busy machine stalls it (~0.5 s), far shorter than a restart


class Verdict(enum.Enum):
    ACCEPTED = 'accepted'
    BAD = 'bad'
    FOREIGN = 'foreign'
    NON_FINITE = 'non_finite'
    STALE = 'stale'
    DUPLICATE = 'duplicate'


@dataclass(frozen=True)
class Command:
    """A command as received: fields of :func:`tether_rig.messages.command_fields`."""

    stamp_ns: int
    tension: float  # [N], possibly non-finite
    seal: str


@dataclass
class CommandGate:
    """Judges commands for one plant; ``counts`` holds one count per :class:`Verdict`."""

    token: str  # the run's pairing_token
    lockstep: bool
    repair_after_s: float = REPAIR_AFTER_S
    sealed: bool = True  # command_seal required; False (off): any publisher is obeyed
    instance: Optional[str] = None  # the paired controller instance
    counts: Counter = field(default_factory=Counter)
    last_accepted_ns: Optional[int] = None
    _owed_since: Optional[float] = None  # first state published since the paired one spoke
    repaired: int = 0  # times the plant paired with a new instance after the first

    def published(self, now: float) -> None:
        """A new state went out at wall time ``now`` [s] (not a re-send)."""
        if self._owed_since is None:
            self._owed_since = now

    def judge(self, command: Optional[Command], plant_stamp_ns: Optional[int],
              now: float) -> Verdict:
        """The verdict on ``command`` (None: malformed) when the plant is at
        ``plant_stamp_ns`` (None: no state published yet), at wall time ``now`` [s]."""
        verdict = self._verdict(command, plant_stamp_ns, now)
        self.counts[verdict] += 1
        if verdict is Verdict.ACCEPTED:
            self.last_accepted_ns = command.stamp_ns
        return verdict

    def _verdict(self, command: Optional[Command], plant_stamp_ns: Optional[int],
                 now: float) -> Verdict:
        if command is None:
            return Verdict.BAD
        if not self._paired(command, now):
            return Verdict.FOREIGN
        if not math.isfinite(command.tension):
            return Verdict.NON_FINITE
        stamp = command.stamp_ns
        if plant_stamp_ns is None:
            return Verdict.STALE
        if stamp == self.last_accepted_ns:
            return Verdict.DUPLICATE
        if self.lockstep:
            fresh = stamp == plant_stamp_ns
        else:
            fresh = (self.last_accepted_ns is None or self.last_accepted_ns < stamp) \
                and stamp <= plant_stamp_ns
        return Verdict.ACCEPTED if fresh else Verdict.STALE

    def _paired(self, command: Command, now: float) -> bool:
        if not self.sealed:  # the open bench: no seal to verify, no instance to pair with
            return True
        instance = pairing.sealed_by(self.token, command.seal, command.stamp_ns,
                                     command.tension)
        if instance is None:
            return False
        if instance != self.instance:
            if self.instance is not None and (self._owed_since is None
                                              or now - self._owed_since < self.repair_after_s):
                return False  # the paired controller is alive: a second one is foreign
            self.repaired += self.instance is not None
            self.instance = instance
        self._owed_since = None
        return True

    def count(self, verdict: Verdict) -> int:
        return self.counts[verdict]


@dataclass
class RealtimeHold:
    """The realtime zero-order hold of the latest accepted command, with its fail-safe."""

    nominal_tension: float  # [N]
    timeout_ns: int  # command_timeout in simulation time [ns]
    start_ns: int = 0  # stamp of the first state: the age of "no command yet"
    held: Optional[tuple[int, float]] = None  # (stamp_ns, T) of the held command

    def hold(self, stamp_ns: int, tension: float) -> None:
        self.held = (stamp_ns, tension)

    def answered(self, plant_stamp_ns: int) -> bool:
        """Whether the held command answers the state the next step starts from."""
        return self.held is not None and self.held[0] == plant_stamp_ns

    def decide(self, plant_stamp_ns: int) -> tuple[float, bool]:
        """(T for the step from ``plant_stamp_ns``, fail-safe on): the held command, or the
        nominal tension before any command (no fail-safe yet) or after ``timeout_ns``."""
        tension, stale, _ = self.applying(plant_stamp_ns)
        return tension, stale

    def applying(self, plant_stamp_ns: int) -> tuple[float, bool, Optional[int]]:
        """:meth:`decide`, and the stamp of the command it holds (None: the nominal
        tension, no command): what the plant records on ``tether/state_true``."""
        since = self.start_ns if self.held is None else self.held[0]
        stale = plant_stamp_ns - since > self.timeout_ns
        if stale or self.held is None:
            return self.nominal_tension, stale, None
        return self.held[1], False, self.held[0]


def lockstep_fail_safe_due(commands_came: bool, timeout_s: float, unanswered_s: float
                           ) -> bool:
    """Lockstep: step the pending state under the nominal tension? Only once commands have
    come, with a timeout set (> 0), after ``unanswered_s`` >= ``timeout_s`` of wall time."""
    return commands_came and timeout_s > 0.0 and unanswered_s >= timeout_s
