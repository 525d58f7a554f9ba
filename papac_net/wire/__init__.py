"""The wire: Zenoh keys, payload schemas, strict codec and session helper.

- :mod:`papac_net.wire.contract`: keys and schemas (the contract; docs/keys.md).
- :mod:`papac_net.wire.codec`: :func:`encode`, strict :func:`decode`, :class:`Inbox`.
- :mod:`papac_net.wire.session`: :func:`open_session` (loopback, no multicast).

``session`` is not imported here, so pure users of the codec do not load zenoh.
"""

from papac_net.wire.codec import REASONS, Guard, Inbox, Outbox, WireError, decode, encode
from papac_net.wire.contract import (
    REGISTRY,
    ROLES,
    SCHEMA_VERSION,
    InvalidIdentifier,
    KeySpec,
    Kind,
    agent_setpoint_key,
    agent_state_key,
    alive_key,
    bridge_command_key,
    bridge_state_key,
    hand_actual_key,
    key_for,
    key_pattern,
    parse_key,
    table_keys,
    task_events_key,
    task_layout_key,
    task_state_key,
    tracker_hand_key,
    validate_id,
)

__all__ = [
    "REASONS",
    "REGISTRY",
    "ROLES",
    "SCHEMA_VERSION",
    "Guard",
    "Inbox",
    "InvalidIdentifier",
    "KeySpec",
    "Kind",
    "Outbox",
    "WireError",
    "agent_setpoint_key",
    "agent_state_key",
    "alive_key",
    "bridge_command_key",
    "bridge_state_key",
    "decode",
    "encode",
    "hand_actual_key",
    "key_for",
    "key_pattern",
    "parse_key",
    "table_keys",
    "task_events_key",
    "task_layout_key",
    "task_state_key",
    "tracker_hand_key",
    "validate_id",
]
