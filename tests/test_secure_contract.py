"""The publisher mapping the access control is generated from covers the contract."""

from __future__ import annotations

from papac_net.wire import contract as c


def test_every_kind_has_its_publishers() -> None:
    assert set(c.PUBLISHERS) == set(c.Kind) == set(c.REGISTRY)
    for kind, roles in c.PUBLISHERS.items():
        assert roles, kind
        assert set(roles) <= set(c.ROLES), (kind, roles)
        assert len(set(roles)) == len(roles), kind


def test_every_role_publishes_its_own_status_and_liveliness() -> None:
    assert set(c.PUBLISHERS[c.Kind.NODE_STATUS]) == set(c.PUBLISHERS[c.Kind.ALIVE]) == set(c.ROLES)


def test_mover_kinds_have_an_order_to_choose_from() -> None:
    assert c.MOVER_KINDS <= set(c.PUBLISHERS)
    for kind in c.MOVER_KINDS:
        assert len(c.PUBLISHERS[kind]) > 1
