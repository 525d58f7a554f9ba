"""The hostile payloads the network tests flood with are what they claim to be."""

import msgpack
import pytest
from netutil import GOOD, absurd, malformed

from papac_net.wire.codec import WireError, decode


@pytest.mark.parametrize("kind", sorted(GOOD))
def test_every_malformed_payload_is_rejected_by_the_codec(kind):
    for name, payload in malformed(kind).items():
        with pytest.raises(WireError):
            decode(kind, payload)
            pytest.fail(f"{kind} {name}: decoded")


@pytest.mark.parametrize("kind", ["hand_actual", "task_state"])
def test_the_default_malformed_set_is_malformed_for_the_other_subscribed_kinds(kind):
    for name, payload in malformed().items():
        with pytest.raises(WireError):
            decode(kind, payload)
            pytest.fail(f"{kind} {name}: decoded")


@pytest.mark.parametrize("kind", sorted(GOOD))
def test_absurd_payloads_are_msgpack_maps_of_this_schema_version(kind):
    for name, payload in absurd(kind).items():
        d = msgpack.unpackb(payload)
        assert isinstance(d, dict) and d["v"] == 1, (kind, name)
