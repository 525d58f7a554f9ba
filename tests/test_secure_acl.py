"""The access control generated from the contract: who may publish what, and the shipped
example equals what the generator writes."""

from __future__ import annotations

import json
import re
from pathlib import Path

from papac_net.secure import acl
from papac_net.secure import cli as certs_cli
from papac_net.secure.certs import NodeId
from papac_net.wire import contract as c

T = "t1"
TASK, AGENT, TRACKER, BRIDGE = (
    NodeId("task", "table"),
    NodeId("agent", "papac"),
    NodeId("tracker", "B"),
    NodeId("bridge", "papac"),
)
VIEWER, CTL = NodeId("viewer", "web"), NodeId("demo", "ctl")


def _keys(node: NodeId, nodes: list[NodeId]) -> set[str]:
    return set(acl.publish_keys(node, T, nodes).values())


def test_each_role_publishes_only_its_own_keys() -> None:
    plain = [TASK, AGENT, TRACKER, VIEWER, CTL]
    assert _keys(TRACKER, plain) == {
        "papac/t1/tracker/B/hand",
        "papac/t1/status/tracker/B",
        "papac/t1/alive/tracker/B",
    }
    # Without a motion bridge the agent moves its own (simulated) hand.
    assert _keys(AGENT, plain) == {
        "papac/t1/agent/papac/setpoint",
        "papac/t1/agent/papac/state",
        "papac/t1/hand/papac/actual",
        "papac/t1/status/agent/papac",
        "papac/t1/alive/agent/papac",
    }
    assert _keys(TASK, plain) == {
        "papac/t1/task/state",
        "papac/t1/task/events",
        "papac/t1/task/layout",
        "papac/t1/status/task/table",
        "papac/t1/alive/task/table",
    }
    assert _keys(VIEWER, plain) == {"papac/t1/status/viewer/web", "papac/t1/alive/viewer/web"}
    assert _keys(CTL, plain) == {"papac/t1/task/control", "papac/t1/status/demo/ctl", "papac/t1/alive/demo/ctl"}


def test_with_a_bridge_the_bridge_alone_moves_the_hand() -> None:
    bridged = [TASK, AGENT, TRACKER, BRIDGE]
    assert "papac/t1/hand/papac/actual" not in _keys(AGENT, bridged)
    assert _keys(BRIDGE, bridged) == {
        "papac/t1/bridge/papac/command",
        "papac/t1/bridge/papac/state",
        "papac/t1/hand/papac/actual",
        "papac/t1/status/bridge/papac",
        "papac/t1/alive/bridge/papac",
    }
    # Another agent's hand is its own business.
    other = NodeId("agent", "second")
    assert "papac/t1/hand/second/actual" in _keys(other, [*bridged, other])


def test_rules_are_default_deny_and_every_write_is_ingress_for_one_subject() -> None:
    nodes = [TASK, AGENT, TRACKER, BRIDGE, VIEWER, NodeId("router", "main")]
    ac = acl.access_control(T, nodes)
    assert ac["enabled"] is True and ac["default_permission"] == "deny"
    rules = {r["id"]: r for r in ac["rules"]}
    assert len(rules) == len(ac["rules"])
    assert {s["id"] for s in ac["subjects"]} == {n.cn for n in nodes if n.role != "router"}
    for s in ac["subjects"]:
        assert s["cert_common_names"] == [s["id"]]
    writes = {"put", "delete", "liveliness_token", "declare_queryable", "reply", "query"}
    for pol in ac["policies"]:
        for rid in pol["rules"]:
            rule = rules[rid]
            assert rule["permission"] == "allow"
            assert all(k.startswith("papac/t1/") for k in rule["key_exprs"])
            ingress = set(rule["messages"]) & writes if rule["flows"] == ["ingress"] else set()
            if ingress - {"query"}:  # writing is one node's own keys only
                assert pol["subjects"] == [pol["id"]], (pol, rule)
                assert not any("*" in k for k in rule["key_exprs"]), rule
    assert "delete" not in {m for r in ac["rules"] if r["flows"] == ["ingress"] for m in r["messages"]}
    # Everyone subscribes and watches liveliness on the table only.
    read = next(p for p in ac["policies"] if p["id"] == "read")
    assert set(read["subjects"]) == {s["id"] for s in ac["subjects"]}
    assert rules["read-subscribe"]["key_exprs"] == ["papac/t1/**"]
    assert rules["read-liveliness"]["key_exprs"] == ["papac/t1/alive/**"]


def test_every_publisher_role_gets_a_put_rule_for_each_of_its_kinds() -> None:
    # One node per role; each kind it may publish appears in one of its rules.
    nodes = [NodeId(role, "x") for role in c.ROLES]
    ac = acl.access_control(T, nodes)
    by_subject = {p["id"]: p["rules"] for p in ac["policies"]}
    rules = {r["id"]: r for r in ac["rules"]}
    for kind, roles in c.PUBLISHERS.items():
        for role in roles:
            node = NodeId(role, "x")
            if kind in c.MOVER_KINDS and acl._mover(kind, "x", nodes) != role:
                continue
            key = acl.publish_keys(node, T, nodes)[kind]
            assert any(key in rules[r]["key_exprs"] for r in by_subject[node.cn]), (kind, role)


def test_shipped_examples_are_what_the_generator_writes() -> None:
    for name, text in certs_cli.examples().items():
        path = certs_cli.EXAMPLES_DIR / name
        assert path.read_text() == text, (
            f"{path} is out of date: regenerate it with "
            "python -c 'from papac_net.secure.cli import write_examples; write_examples()'"
        )
        body = "".join(line for line in text.splitlines(keepends=True) if not line.startswith("//"))
        assert json.loads(body)["scouting"]["multicast"]["enabled"] is False


def test_deploy_doc_embeds_the_generated_table() -> None:
    text = (Path(__file__).resolve().parents[1] / "docs" / "deploy.md").read_text()
    m = re.search(r"<!-- BEGIN GENERATED: publishers -->\n(.*)\n<!-- END GENERATED: publishers -->", text, re.S)
    assert m is not None, "docs/deploy.md lacks the generated block markers"
    assert m.group(1) == acl.markdown_publishers(), (
        "docs/deploy.md is stale: replace the generated block with "
        "`python -c 'from papac_net.secure.acl import markdown_publishers; print(markdown_publishers())'`"
    )
