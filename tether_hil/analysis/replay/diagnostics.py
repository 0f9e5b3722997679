"""The nodes' ``/diagnostics`` as a bag recorded them: the last status of a node, typed."""
from __future__ import annotations

from typing import Any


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


def last_status(bag_messages, node_name: str) -> dict[str, Any]:
    """The values of ``node_name``'s last /diagnostics status in the bag, typed
    (:func:`typed_value`); ``message`` is the status message."""
    from tether_rig import messages

    found: dict[str, str] = {}
    for m in bag_messages:
        if m.topic.lstrip('/') == messages.DIAGNOSTICS_TOPIC.lstrip('/'):
            for name, _, message, values in messages.diagnostics_values(
                    messages.deserialize(m.data, messages.DIAGNOSTICS_TOPIC)):
                if name == node_name:
                    found = {k: typed_value(v) for k, v in values.items()} | {
                        'message': message}
    return found
