"""The simulated hardware loop CI runs: task, simulated-human tracker bridge, agent and
motion bridge with the MuJoCo arm, each its own process over Zenoh on loopback."""

import json
import math
import subprocess
import sys
from pathlib import Path

from netutil import records

from bridges.motion import path_time
from bridges.motion.drivers.sim_arm import default_base_pose


def tail_crossings(path, side: str) -> int:
    """How often a hand path (t, x, y, z samples) passes between the arm's base and its edge:
    crosses the ray from the base axis along the base frame's x axis (toward the edge)."""
    bx, by, yaw = default_base_pose(side)
    ux, uy = math.cos(yaw), math.sin(yaw)
    n = 0
    for (_, x0, y0, _), (_, x1, y1, _) in zip(path, path[1:]):
        a = -(x0 - bx) * uy + (y0 - by) * ux  # signed distances from the ray's line
        b = -(x1 - bx) * uy + (y1 - by) * ux
        if a * b < 0.0:
            s = a / (a - b)
            n += (x0 + s * (x1 - x0) - bx) * ux + (y0 + s * (y1 - y0) - by) * uy > 0.0
    return n


def running_nodes() -> str:
    """The command lines of papac processes running now (from /proc), one per line."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            args = cmdline.read_bytes().split(b"\0")
        except OSError:  # gone meanwhile
            continue
        if b"papac_net.cli" in args:
            found.append(" ".join(a.decode(errors="replace") for a in args).strip())
    return "\n".join(found)


def test_sim_arm_loop_30_trials_no_limit_or_separation_violation(tmp_path, watch, capsys):
    # 32 trials asked, >= 30 must complete: a trial the arm cannot finish within the
    # task's 20 s (docs/fidelity.md, bridge section) is recorded, not hidden; the safety
    # figures below must hold for every one of them.
    watch.add_dir(tmp_path / "run")  # the nodes' logs: a traceback in any fails the test
    # Nodes another test left running would compete for the two cores at real-time
    # priority: named in the failure message, if any.
    strays = running_nodes()
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "papac_net.cli",
            "demo",
            "--driver",
            "sim-arm",
            "--trials",
            "32",
            "--seed",
            "2",
            "--json",
            "--out",
            str(tmp_path / "run"),
            "--timeout",
            "900",
        ],
        capture_output=True,
        text=True,
        timeout=960,
    )
    watch.add_text("demo", out.stdout + out.stderr)
    assert out.returncode in (0, 1) and "died" not in out.stderr, out.stderr[-3000:] + out.stdout[-2000:]
    s = json.loads(out.stdout.strip().splitlines()[-1])
    assert s["trials_completed"] >= 30, s
    # Checked by the demo's own subscriber on bridge/<id>/command, independent of the bridge.
    why = json.dumps({k: s.get(k) for k in (
        "trials_completed", "commands_checked", "limit_violations", "separation_violations", "min_separation_m",
        "protective_stops", "watchdog_stops", "tracking_error_p99_m", "tracking_error_max_m", "bridge_loop",
        "restarts", "setpoint_gap_max_ms", "setpoint_gaps_over_100ms", "setpoint_gaps_late_in_transit",
        "separation_violation_examples")})  # fmt: skip
    # The bridge logs each watchdog stop with its cause (arrivals, refusals), and gaps over 50 ms.
    log = (tmp_path / "run" / "bridge.log").read_text()
    why += "".join(ln for ln in log.splitlines(True) if "watchdog stop" in ln or "setpoint gap" in ln)
    why += f"\nnodes already running when the test began: {strays or 'none'}"
    assert s["commands_checked"] > 30 * 1000, why
    assert s["limit_violations"] == 0, why
    assert s["separation_violations"] == 0, why
    assert s["min_separation_m"] is not None and s["tracking_error_p99_m"] is not None
    # The bridge commands the arm's joints within their limits, so the simulated tool point
    # follows the commanded one (it lagged by 0.13 m p99 with Cartesian smoothing).
    assert s["tracking_error_p99_m"] <= 0.005, why
    # No false watchdog stops (no setpoint for 0.1 s), and SSM stops are rare: PAPAc keeps
    # its own margin, so the stop is a backstop (at most 2 per 30 trials; 0-1 measured on
    # this seed, docs/fidelity.md).
    assert s["watchdog_stops"] == 0, why
    assert s["protective_stops"] <= 2, why
    assert s["restarts"] == {"task": 0, "agent": 0, "tracker": 0, "bridge": 0}
    # The arm's bound on its own paths (time-optimal at its joint limits, jerk free) is a
    # lower bound: every movement got one, and the bridge beat it only where resampling
    # the path at 2 cm misreads it (a short hook and lift: 1 of 194 movements in six runs
    # measured, bound / measured 1.31 there and 0.73 at 4 cm; docs/fidelity.md).
    bounds = {k: s.get(k) for k in (
        "agent_reach_s", "agent_reach_bound_s", "agent_carry_s", "agent_carry_bound_s", "trial_time_mean_s",
        "trial_time_bound_mean_s", "movements_bounded", "movements_unbounded", "movement_bound_ratio_max",
        "movements_over_bound")}  # fmt: skip
    assert s["movements_bounded"] >= 30 and s["movements_unbounded"] == 0, bounds
    assert 0.3 < s["movement_bound_ratio_max"] and s["movements_over_bound"] <= s["movements_bounded"] // 20, bounds
    assert 0.5 < s["agent_reach_bound_s"] < s["agent_reach_s"], bounds
    assert 0.5 < s["agent_carry_bound_s"] < s["agent_carry_s"], bounds
    assert 2.0 < s["trial_time_bound_mean_s"] < s["trial_time_mean_s"], bounds
    # The same figures from the run folder afterwards, as a user computes them.
    path_time.main([str(tmp_path / "run")])
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again == {k: s[k] for k in again}
    # The arm reports its keep-out and PAPAc goes round its base on the table side: the
    # measured hand never passes between the base and the edge (before the keep-out, a
    # fifth of straight paths between task points did).
    trials = records(tmp_path / "run" / "trials.jsonl")
    assert len(trials) >= 30
    assert sum(tail_crossings(r["paths"]["papac"], r["sides"]["papac"]) for r in trials) == 0
