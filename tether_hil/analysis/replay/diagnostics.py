"""The nodes' ``/diagnostics`` as a bag recorded them: the rig's own statuses (sealed by its
nodes), typed."""
from __future__ import annotations

from typing import Any, Optional

from tether_rig import pairing
from tether_rig.names import RIG_STATUS_NODES


def typed_value(text: str) -> Any:
    """A /diagnostics value (always a string) as the bool, int or float it spells."""
    if text in ('True', 'False', 'true', 'false'):
        return text in ('True', 'true')
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def rig_statuses(data: bytes, token: Optional[str], statuses: dict[str, dict[str, Any]]
                 ) -> int:
    """Enter the rig's own statuses of one /diagnostics message in ``statuses`` (node ->
    typed values, the message as ``message``); the number of statuses under a rig node's
    name that node did not seal (with a ``token``; without one, a name is taken as it is),
    and of messages that do not decode, which are foreign."""
    from tether_rig import messages as msgs

    try:
        msg = msgs.deserialize(data, msgs.DIAGNOSTICS_TOPIC)
        found = msgs.diagnostics_values(msg)
        seals = msgs.diagnostics_seals(msg)
    except Exception:  # noqa: BLE001 (not the rig's: its nodes publish well-formed ones)
        return 1
    foreign = 0
    for (name, _, message, values), seal in zip(found, seals):
        if name not in RIG_STATUS_NODES:
            continue
        if token and not pairing.status_sealed(token, seal, name, message, values):
            foreign += 1
            continue
        statuses[name] = {k: typed_value(v) for k, v in values.items()} | {'message': message}
    return foreign
