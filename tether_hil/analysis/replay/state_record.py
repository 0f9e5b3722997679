"""The states of a bag, on ``tether/state`` and ``tether/state_true``: the plant's (sealed
with its recorded token, :func:`tether_rig.messages.state_sealed`) and the others, which
are counted by topic and never used as the plant's. A bag from before the state seal (no
state verifies) is read as before: every state is the plant's."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from tether_hil.bag.format import shorten
from tether_rig.errors import DamagedBagError

NOT_NAMED = -2  # applied command stamp: the state's tether/state_true names no command


@dataclass
class StateStreams:
    """Collects the states in recorded order (:meth:`add`), then sorts them out
    (:meth:`finish`)."""

    token: Optional[str]  # the plant's recorded pairing_token; None: not recorded
    where: str  # the bag, for errors
    # (topic name, sealed, fields or None if malformed, frame_id if not sealed)
    received: list[tuple] = field(default_factory=list)
    malformed: Optional[str] = None  # the first unsealed state not laid out as a state

    def add(self, index: int, topic: str, msg: Any, sent_ns: int) -> None:
        """Message ``index`` of the bag, a state on ``topic`` (sent at ``sent_ns``). A
        sealed state that is malformed is a DamagedBagError at once; an unsealed one only
        if the bag turns out to have no state seals."""
        from tether_rig import messages as msgs

        name = topic.lstrip('/')
        genuine = self.token is not None and msgs.state_sealed(msg, self.token, name)
        try:
            stamp, state, tension = msgs.msg_to_state(msg)
            fields = (stamp, state, tension, sent_ns) if name == msgs.STATE_TOPIC else \
                (stamp, state, msgs.requested_tension(msg), msgs.command_stamp(msg))
        except ValueError as err:
            why = (f'{self.where}: message {index} on {topic} is malformed or does not '
                   f'decode: {type(err).__name__}: {shorten(str(err))}')
            if genuine:
                raise DamagedBagError(why) from err
            self.malformed = self.malformed or why
            fields = None
        self.received.append((name, genuine, fields, '' if genuine else
                              (msg.header.frame_id[:40], msgs.stamp_to_ns(msg.header.stamp))))

    def finish(self) -> dict[str, Any]:
        """The plant's states as lists (``stamps``, ``states``, ``applied``, ``published``;
        ``truth``: stamp -> (true state, requested T, applied command stamp), the first
        per stamp), ``resent`` (identical re-sends dropped), ``states_sealed``,
        ``foreign_states`` (topic -> count) and ``first_foreign_state``."""
        from tether_rig import messages as msgs

        sealed = any(genuine for _, genuine, _, _ in self.received)
        if not sealed and self.malformed:
            raise DamagedBagError(self.malformed)
        out: dict[str, Any] = {'stamps': [], 'states': [], 'applied': [], 'published': [],
                               'truth': {}, 'resent': 0, 'states_sealed': sealed,
                               'foreign_states': {}, 'first_foreign_state': ''}
        stamps, states, applied = out['stamps'], out['states'], out['applied']
        foreign = out['foreign_states']
        for name, genuine, fields, seen in self.received:
            if sealed and not genuine:
                foreign['/' + name] = foreign.get('/' + name, 0) + 1
                if not out['first_foreign_state']:
                    out['first_foreign_state'] = (f'/{name} t = {seen[1]} ns, frame_id '
                                                  f'{seen[0]!r}')
            elif name == msgs.STATE_TOPIC:
                stamp, state, tension, sent = fields
                if stamps and stamps[-1] == stamp and states[-1] == state \
                        and applied[-1] == tension:
                    out['resent'] += 1
                    continue
                stamps.append(stamp)
                states.append(state)
                applied.append(tension)
                out['published'].append(sent)
            else:
                stamp, state, requested, command = fields
                out['truth'].setdefault(stamp, (state, requested,
                                                NOT_NAMED if command is None else command))
        return out
