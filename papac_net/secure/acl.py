"""The router's access control for one table, generated from the wire contract.

Default deny.  Every node on the table may *read*: subscribe to the table's keys, watch
its liveliness tokens and query the layout.  What a node may *write* is
:data:`papac_net.wire.contract.PUBLISHERS`, each key for itself only: a tracker its own
``tracker/<id>/hand``, an agent its setpoint and state, and so on, plus every node its
own ``status`` and ``alive`` token.  Subjects are matched by the common name of the
node's current certificate (``<role>-<id>.<generation>``, exactly), so a certificate is
one node, and a node's earlier certificates have no rights at all, not even to read.

Zenoh filters each message type on its own, in each direction (``ingress``: from the
subject into the router; ``egress``: from the router to the subject), and says nothing
when it drops one, so each rule below names exactly the types one kind of traffic
needs (each checked by taking it out and watching tests/test_secure.py fail): a
liveliness token is ``liveliness_token`` in from its holder and out to everyone, a
liveliness subscription ``declare_liveliness_subscriber`` in; a query is ``query`` in
from the querier and out to the queryable, ``reply`` in from it and out to the querier.
``liveliness_query`` (a subscription's history, a liveliness get) is allowed too,
though with every node a client of one router the router answers those itself from the
tokens it holds, and they pass without it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from papac_net.secure.certs import NodeId
from papac_net.wire import contract as c

#: Message types a subject receives from the router (egress) when it reads a table.
READ_EGRESS = (
    "put",
    "delete",
    "declare_subscriber",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)


def _mover(kind: c.Kind, id_: str, nodes: Sequence[NodeId]) -> str | None:
    for role in c.PUBLISHERS[kind]:
        if NodeId(role, id_) in nodes:
            return role
    return None


def publish_keys(node: NodeId, table: str, nodes: Sequence[NodeId]) -> dict[c.Kind, str]:
    """The concrete key of every kind ``node`` may publish on ``table`` (for the layout:
    declare and reply; for ``alive``: hold the token), given the whole deployment
    ``nodes`` (which decides who moves an agent's hand, :data:`~c.MOVER_KINDS`)."""
    out: dict[c.Kind, str] = {}
    for kind, roles in c.PUBLISHERS.items():
        if node.role not in roles:
            continue
        if kind in c.MOVER_KINDS and _mover(kind, node.id, nodes) != node.role:
            continue
        names = c.REGISTRY[kind].params[1:]
        out[kind] = c.key_for(kind, table, **{n: (node.role if n == "role" else node.id) for n in names})
    return out


def access_control(
    table: str, nodes: Sequence[NodeId], generations: Mapping[NodeId, int] | None = None
) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for ``table`` and these nodes (routers are
    left out: the router is the one enforcing it).  ``generations``: each node's current
    certificate (:meth:`NodeId.cert_cn`; missing: 0), the only one given rights."""
    gens = generations or {}
    c.validate_id(table, "table")
    members = [n for n in nodes if n.role != "router"]
    everything = c.table_keys(table)
    alive = c.key_pattern(c.Kind.ALIVE, table).rsplit("/", 2)[0] + "/**"
    layout = c.task_layout_key(table)
    rules: list[dict[str, Any]] = [
        {
            "id": "read-subscribe",
            "messages": ["declare_subscriber"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [everything],
        },
        {
            "id": "read-liveliness",
            "messages": ["declare_liveliness_subscriber", "liveliness_query"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [alive],
        },
        {
            "id": "read-layout",
            "messages": ["query"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [layout],
        },
        {
            "id": "read-deliver",
            "messages": list(READ_EGRESS),
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [everything],
        },
    ]
    policies: list[dict[str, Any]] = [
        {"id": "read", "rules": [r["id"] for r in rules], "subjects": [n.cn for n in members]}
    ]
    subjects = [{"id": n.cn, "cert_common_names": [n.cert_cn(gens.get(n, 0))]} for n in members]
    for node in members:
        keys = publish_keys(node, table, members)
        own: list[dict[str, Any]] = []
        puts = [k for kind, k in keys.items() if c.REGISTRY[kind].style == "pub/sub"]
        if puts:
            own.append(
                {
                    "id": f"{node.cn}-put",
                    "messages": ["put"],
                    "flows": ["ingress"],
                    "permission": "allow",
                    "key_exprs": puts,
                }
            )
        if c.Kind.ALIVE in keys:
            own.append(
                {
                    "id": f"{node.cn}-token",
                    "messages": ["liveliness_token"],
                    "flows": ["ingress"],
                    "permission": "allow",
                    "key_exprs": [keys[c.Kind.ALIVE]],
                }
            )
        if c.Kind.TASK_LAYOUT in keys:
            # The queryable is declared and answers (ingress); the queries reach it (egress).
            own.append(
                {
                    "id": f"{node.cn}-layout",
                    "messages": ["declare_queryable", "reply"],
                    "flows": ["ingress"],
                    "permission": "allow",
                    "key_exprs": [keys[c.Kind.TASK_LAYOUT]],
                }
            )
            own.append(
                {
                    "id": f"{node.cn}-layout-queries",
                    "messages": ["query"],
                    "flows": ["egress"],
                    "permission": "allow",
                    "key_exprs": [keys[c.Kind.TASK_LAYOUT]],
                }
            )
        rules += own
        policies.append({"id": node.cn, "rules": [r["id"] for r in own], "subjects": [node.cn]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def markdown_publishers() -> str:
    """The generated table of docs/deploy.md: what each role's certificate may write."""
    out = ["| role | may publish (`<id>`: the node's own id) |", "|---|---|"]
    for role in c.ROLES:
        keys = []
        for kind, roles in c.PUBLISHERS.items():
            if role not in roles:
                continue
            spec = c.REGISTRY[kind]
            key = spec.pattern.replace("<role>", role)
            for name in spec.params[1:]:
                key = key.replace(f"<{name}>", "<id>")
            what = {"queryable": " (declare, reply)", "liveliness": " (token)"}.get(spec.style, "")
            if kind in c.MOVER_KINDS and roles.index(role) > 0:
                what += f" only with no {', '.join(roles[: roles.index(role)])} of the same id"
            keys.append(f"`{key}`{what}")
        out.append(f"| {role} | {', '.join(keys)} |")
    return "\n".join(out)
