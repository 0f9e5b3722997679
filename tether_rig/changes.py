"""Run-time parameter changes of the rig's nodes: the record each node publishes on
``tether/parameter_changes`` and the rules that refuse a change (no ROS).

A record is one JSON object in a ``std_msgs/msg/String`` (docs/contract.md, section 2):

``node``, ``name``
    the node and the parameter;
``old``, ``value``
    the values before and after (JSON: number, string, bool, list or null);
``stamp_ns``
    simulation time [ns] of the first state the new value applies to: the plant's current
    state when it took the change (the step from it is the first under the new value), the
    controller's first state answered under it;
``step``
    that state's index (``stamp_ns`` over the plant's step; the controller, which does not
    know the plant's step, leaves it to the reader: null);
``wall_ns``
    system time [ns] the node took the change;
``law``
    the controller only: the law it derived (:meth:`TensionLaw.summary`), which the replay
    uses from that step, as it uses the bag's law record before;
``seal``
    :func:`tether_rig.pairing.seal_status` keyed with the run's ``pairing_token`` over the
    other fields, so that ``bag check`` tells the rig's records from a stray node's.

Changes at start-up (params files, ``-p``) are not changes: the record starts from the
values the node was built with. Refused at run time (:func:`refusal`): every change while
``freeze_parameters`` is on, and whatever would split the rig's clock or cannot apply.
"""
from __future__ import annotations

import array
import json
import math
from typing import Any, Mapping, Optional

from tether_rig import pairing

FREEZE_PARAMETER = 'freeze_parameters'
FROZEN_REASON = 'parameters frozen for this run (--freeze-parameters)'
# The rig's clock and the run's identity: set at start-up, on every node alike
START_ONLY = {'mode': 'the rig\'s clock: it would split it (every node must run on one)',
              'time_scale': 'the rig\'s clock: it would split it (every node must run on one; '
                            'lockstep has none to scale)',
              'pairing_token': 'the plant would refuse every later command',
              FREEZE_PARAMETER: 'it says whether the run takes changes at all'}
FIELDS = ('node', 'name', 'old', 'value', 'stamp_ns', 'step', 'wall_ns')


def refusal(name: str, old: Any, new: Any, frozen: bool) -> Optional[str]:
    """Why a run-time change of ``name`` from ``old`` to ``new`` is refused by every node,
    or None (the node's own rules come after)."""
    if frozen:
        return FROZEN_REASON
    if name in START_ONLY and new != old:
        return f'{name} = {new!r}: set at start-up only ({START_ONLY[name]})'
    return None


def stop_refusal(steps: int, step: int) -> Optional[str]:
    """The plant: why ``stop_after_steps`` = ``steps`` cannot apply at ``step``, or None."""
    if steps <= step:
        return (f'stop_after_steps = {steps}: must be above the current step {step} at run '
                'time (0, no limit, too: the run would never end)')
    return None


def record(node: str, name: str, old: Any, value: Any, stamp_ns: int, step: Optional[int],
           wall_ns: int, token: str, law: Optional[Mapping[str, Any]] = None) -> str:
    """The JSON text of one change record, sealed with ``token``."""
    body = dict(zip(FIELDS, (node, name, old, value, stamp_ns, step, wall_ns)))
    if law is not None:
        body['law'] = dict(law)
    body['seal'] = seal(token, body)
    return json.dumps(body, allow_nan=False, sort_keys=True)


def seal(token: str, body: Mapping[str, Any]) -> str:
    """The seal of a record's ``body`` (its fields but ``seal``) with ``token``."""
    return pairing.seal_status(token, str(body.get('node')), str(body.get('name')),
                               _texts(body))


def _texts(body: Mapping[str, Any]) -> dict[str, str]:
    return {k: json.dumps(v, sort_keys=True) for k, v in body.items() if k != 'seal'}


def parse(text: str, token: Optional[str]) -> tuple[Optional[dict[str, Any]], str]:
    """(the record, '') of a change record's text, or (None, why it is not the rig's): not
    a JSON object with the fields, or (with a ``token``) not sealed by it."""
    try:
        body = json.loads(text)
    except ValueError:
        return None, 'not JSON'
    if not isinstance(body, dict) or any(k not in body for k in FIELDS):
        return None, f'not a change record (fields {", ".join(FIELDS)})'
    if not isinstance(body['stamp_ns'], int) or isinstance(body['stamp_ns'], bool) \
            or body['stamp_ns'] < 0:
        return None, f'stamp_ns {body["stamp_ns"]!r} is not a simulation time [ns]'
    if token and not pairing.status_sealed(token, str(body.get('seal', '')), str(body['node']),
                                           str(body['name']), _texts(body)):
        return None, 'not sealed by the rig\'s node (pairing_token)'
    return body, ''


def plain(value: Any) -> Any:
    """A parameter value as JSON holds it (a non-finite float as its text)."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, (list, tuple, array.array)):
        return [plain(v) for v in value]
    return value
