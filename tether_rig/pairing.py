"""Command pairing: the seal that ties a tension command to the rig's controller (no ROS).

The Python client library of Jazzy gives a subscription callback no publisher identity
(its message info holds timestamps and sequence numbers only; ``publisher_gid`` came later),
and the Fast DDS of the ROS wheels has no DDS Security, so the rig seals its own commands.
The controller writes into ``header.frame_id`` of each command

    ``<instance>:<mac>``

where ``instance`` is a random id drawn once per controller process and ``mac`` the first
``MAC_HEX`` hex digits of HMAC-SHA256 keyed with the run's ``pairing_token`` over the
instance, the stamp of the answered state and the IEEE-754 bits of the tension. A node on
the domain that does not run the rig's controller with the run's token cannot produce it:
not by publishing a hand-made command, not by copying a state's header, not by replaying a
sealed command with another tension or stamp, and not from an earlier run (another token).
The plant and the controller seal their ``/diagnostics`` status the same way
(:func:`seal_status`, in the status's ``hardware_id``), so that a run and ``bag check`` read
the rig's own reports (its refusals, its counts) and tell a stray node's apart.
It is an integrity check against accidents and stray nodes, not security: the token is a
parameter, visible to whoever can list the nodes' parameters, and stored in the bag, so
whoever holds the bag can seal commands again (see the README, "Command integrity"). The
byte layout, with a worked example held to this code by ``test/unit/test_contract.py``, is
in docs/contract.md, section 4.

The plant seals each state it publishes the same way (:func:`seal_state`, section 4 of the
contract too): ``header.frame_id`` = ``<body>:<mac>``, the MAC over the topic's kind
(``state``, ``state_true``), the body (what the frame_id said before: empty, or the command
stamp of a realtime true state), the stamp and the nine floats of position, velocity and
effort. The controller answers only states whose seal verifies (:func:`state_sealed`), and
``bag check`` takes only those as the plant's.
"""
from __future__ import annotations

import hashlib
import hmac
import json
import secrets
import struct
from typing import Mapping, Optional, Sequence

MAC_HEX = 16  # hex digits kept of the HMAC-SHA256 (64 bits)
INSTANCE_CHARS = 8  # length of a controller instance id (new_instance: hex digits)
SEPARATOR = ':'
STATE_KINDS = ('state', 'state_true')  # the kind sealed in a state: its topic's last part
STATE_VALUES = 9  # floats sealed in a state: position, velocity, effort (3 each)


def new_instance() -> str:
    """A random controller instance id (drawn once per controller process)."""
    return secrets.token_hex(INSTANCE_CHARS // 2)


def new_token() -> str:
    """A random pairing token for one run (``tether-hil run`` gives it to both nodes)."""
    return 'run-' + secrets.token_hex(16)  # a letter first: never read as a number


def _mac(token: str, instance: str, stamp_ns: int, tension: float) -> str:
    payload = (instance.encode() + b'|' + struct.pack('<q', stamp_ns)
               + struct.pack('<d', tension))
    return hmac.new(token.encode(), payload, hashlib.sha256).hexdigest()[:MAC_HEX]


def seal(token: str, instance: str, stamp_ns: int, tension: float) -> str:
    """The ``frame_id`` of a command of ``instance`` answering ``stamp_ns`` with ``tension``."""
    return f'{instance}{SEPARATOR}{_mac(token, instance, stamp_ns, tension)}'


def sealed_by(token: str, frame_id: str, stamp_ns: int, tension: float) -> Optional[str]:
    """The controller instance that sealed this command with ``token``, or None if no
    instance did (no seal, another token, or another stamp or tension than it sealed)."""
    instance, sep, mac = frame_id.partition(SEPARATOR)
    if not sep or len(instance) != INSTANCE_CHARS or len(mac) != MAC_HEX:
        return None
    try:
        expected = _mac(token, instance, stamp_ns, tension)
    except (struct.error, OverflowError):  # a stamp beyond int64
        return None
    return instance if hmac.compare_digest(expected, mac) else None


def _state_mac(token: str, kind: str, body: str, stamp_ns: int,
               values: Sequence[float]) -> str:
    payload = (kind.encode() + b'|' + body.encode() + b'|' + struct.pack('<q', stamp_ns)
               + struct.pack(f'<{STATE_VALUES}d', *values))
    return hmac.new(token.encode(), payload, hashlib.sha256).hexdigest()[:MAC_HEX]


def seal_state(token: str, kind: str, stamp_ns: int, values: Sequence[float],
               body: str = '') -> str:
    """The ``frame_id`` of a state of ``kind`` (``STATE_KINDS``): ``body`` + ':' + MAC;
    ``values``: position, velocity, effort (3 each), as in the message."""
    return f'{body}{SEPARATOR}{_state_mac(token, kind, body, stamp_ns, values)}'


def state_sealed(token: str, kind: str, frame_id: str, stamp_ns: int,
                 values: Sequence[float]) -> bool:
    """Whether a state of ``kind`` carries the plant's seal with ``token``."""
    body, sep, mac = frame_id.rpartition(SEPARATOR)
    if not sep or len(mac) != MAC_HEX or len(values) != STATE_VALUES:
        return False
    try:
        expected = _state_mac(token, kind, body, stamp_ns, values)
    except (struct.error, OverflowError):  # a stamp beyond int64
        return False
    return hmac.compare_digest(expected, mac)


def state_body(frame_id: str) -> str:
    """The ``frame_id`` of a state without its seal (a bag from before the seal: as is)."""
    body, sep, _ = frame_id.rpartition(SEPARATOR)
    return body if sep else frame_id


def _status_mac(token: str, name: str, message: str, values: Mapping[str, str]) -> str:
    payload = json.dumps([name, message, sorted(values.items())]).encode()
    return hmac.new(token.encode(), b'status|' + payload, hashlib.sha256).hexdigest()[:MAC_HEX]


def seal_status(token: str, name: str, message: str, values: Mapping[str, str]) -> str:
    """The ``hardware_id`` of a /diagnostics status of the rig's node ``name``."""
    return f'{name}{SEPARATOR}{_status_mac(token, name, message, values)}'


def status_sealed(token: str, hardware_id: str, name: str, message: str,
                  values: Mapping[str, str]) -> bool:
    """Whether a /diagnostics status carries the seal of the rig's node ``name``."""
    return hmac.compare_digest(seal_status(token, name, message, values), hardware_id)
