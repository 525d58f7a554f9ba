"""``papac bench tables``: real routers and trios, briefly; the JSON lines' fields and sanity."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def _bench(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "bench", "tables", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def test_one_and_two_tables_through_one_router(tmp_path, watch):
    out = _bench("--tables", "1,2", "--seconds", "4", "--out", str(tmp_path / "logs"))
    watch.add_text("bench tables", out.stdout + out.stderr)
    watch.add_dir(tmp_path / "logs" / "plain-1")
    watch.add_dir(tmp_path / "logs" / "plain-2")
    assert out.returncode == 0, out.stderr[-3000:]
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert [(d["bench"], d["network"], d["tables"]) for d in lines] == [("tables", "plain", 1), ("tables", "plain", 2)]
    for d in lines:
        assert d["seconds"] >= 4.0 and d["trigger"] == "rate"
        assert [t["table"] for t in d["per_table"]] == [f"bench{k}" for k in range(d["tables"])]
        for fig in [*d["per_table"], d["all_tables"]]:
            # 120 Hz samples for 4 s: most of them named by a setpoint.
            assert fig["n"] > 100, fig
            assert 0.0 <= fig["p50_ms"] <= fig["p99_ms"] < 1000.0, fig
        assert d["all_tables"]["n"] == sum(t["n"] for t in d["per_table"])
        assert d["cpu_s_per_s"] > 0 and d["cpu_s_per_s_per_table"] > 0
        roles = d["cpu_s_per_s_by_role"]
        assert set(roles) == {"router", "task", "agent", "tracker"} and all(v > 0 for v in roles.values()), roles
        assert sum(roles.values()) == pytest.approx(d["cpu_s_per_s"], abs=0.01)
        assert d["cores"] >= 1 and 0 < d["machine_share"] and d["observer_cpu_s_per_s"] >= 0
        assert 0 < d["host_busy_share"] <= 1.0
        assert all(0 < t["samples_per_s"] <= 130 for t in d["per_table"]), d["per_table"]  # 120 Hz trackers
    # Both tables' processes are counted: two trios cost more than one.
    assert lines[1]["cpu_s_per_s_by_role"]["agent"] > lines[0]["cpu_s_per_s_by_role"]["agent"]


def test_agents_triggered_by_samples(tmp_path, watch):
    out = _bench("--tables", "1", "--seconds", "3", "--trigger", "sample", "--out", str(tmp_path / "logs"))
    watch.add_text("bench tables", out.stdout + out.stderr)
    watch.add_dir(tmp_path / "logs" / "plain-1")
    assert out.returncode == 0, out.stderr[-3000:]
    (d,) = [json.loads(line) for line in out.stdout.splitlines()]
    assert d["trigger"] == "sample" and d["all_tables"]["n"] > 100, d
    assert 0.0 <= d["all_tables"]["p50_ms"] <= d["all_tables"]["p99_ms"], d


def test_plain_and_secure_networks_in_one_run(tmp_path, watch):
    """Two tables through a mutual-TLS router with access control, beside the plain one:
    both tables answer through it (the merged per-table rules let each role publish its
    own keys on every bench table)."""
    logs = tmp_path / "logs"
    out = _bench("--tables", "2", "--seconds", "3", "--network", "plain", "--network", "secure", "--out", str(logs))
    watch.add_text("bench tables", out.stdout + out.stderr)
    watch.add_dir(logs / "plain-2")
    watch.add_dir(logs / "secure-2")
    assert out.returncode == 0, out.stderr[-3000:]
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert [(d["network"], d["tables"]) for d in lines] == [("plain", 2), ("secure", 2)]
    secure = lines[1]
    assert all(t["n"] > 50 for t in secure["per_table"]), secure["per_table"]
    assert "tls/127.0.0.1:" in (logs / "secure-2" / "router.log").read_text()


@pytest.mark.parametrize(
    "args,option,reason",
    [
        (["--tables", "0"], "--tables", "each count must be 1..64"),
        (["--tables", "1,x"], "--tables", "comma-separated integers"),
        (["--network", "nope"], "--network", "invalid choice"),
        (["--seconds", "0"], "--seconds", "must be a number > 0"),
        (["--trigger", "often"], "--trigger", "invalid choice"),
    ],
)
def test_bad_values_are_refused_by_name(args, option, reason):
    out = _bench(*args, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert f"argument {option}" in last and reason in last, last
