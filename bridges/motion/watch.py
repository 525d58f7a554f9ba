"""The demo's independent watch on a motion bridge: every published command checked
against the limits (:class:`bridges.motion.checker.StreamChecker`) from another process
than the bridge's, and the bridge's figures for the demo's JSON summary, with the arm's
bound on its own paths (:mod:`bridges.motion.path_time`) for a joint-space driver.

Registered as the ``papac.watches`` plug-in ``motion`` (papac_net never imports bridges/).
"""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

from bridges.motion.checker import StreamChecker
from bridges.motion.config import MotionConfig
from bridges.motion.path_time import movement_bounds, run_arms
from papac_net.config import load_toml
from papac_net.nodes.node import call_yielding
from papac_net.nodes.task_node import read_trials
from papac_net.wire import contract as c
from papac_net.wire.codec import WireError, decode
from papac_net.wire.session import open_session


class CommandWatch:
    """The independent checker on the published command stream of the bridge for ``agent``
    (limits, and separation from ``human``'s tracked hand), in the demo's process."""

    def __init__(
        self,
        table: str,
        config_path: Path | None,
        port: int,
        agent: str = "papac",
        human: str = "human",
        zenoh_config: Path | None = None,
    ) -> None:
        """``port``: the loopback port the table's task (or router) listens on;
        ``zenoh_config``: a client config to open instead (a secure table's certificate)."""
        self.agent = agent
        mc = load_toml(MotionConfig, config_path)
        lim, sep = mc.limits, mc.separation
        self.checker = StreamChecker(
            dt=1.0 / mc.bridge.rate_hz,
            v_max=lim.max_velocity,
            a_max=tuple(max(a, b) for a, b in zip(lim.max_acceleration, lim.brake_acceleration)),
            j_max=tuple(max(a, b) for a, b in zip(lim.max_jerk, lim.brake_jerk)),
            min_separation=sep.intrusion_distance_m + sep.human_uncertainty_m + sep.robot_uncertainty_m,
        )
        self.lock = threading.Lock()
        # Its callbacks check every command at the bridge's rate, on threads that yield to
        # the control loop's processes (they would compete with them for the CPU).
        call_yielding(self._subscribe, table, port, human, zenoh_config)

    def _subscribe(self, table: str, port: int, human: str, zenoh_config: Path | None) -> None:
        if zenoh_config is not None:
            self.session = open_session(str(zenoh_config))
        else:
            self.session = open_session(connect=[f"tcp/127.0.0.1:{port}"], listen=["tcp/127.0.0.1:0"])
        agent = self.agent

        def on_cmd(sample) -> None:
            try:
                m = decode(c.Kind.BRIDGE_COMMAND, sample.payload.to_bytes())
            except WireError:
                return
            joints = getattr(m, "joints", None)
            with self.lock:
                self.checker.command(m.seq, m.p, m.vel, m.acc, joints if isinstance(joints, dict) else None, m.t)

        def on_state(sample) -> None:
            try:
                m = decode(c.Kind.BRIDGE_STATE, sample.payload.to_bytes())
            except WireError:
                return
            jl = getattr(m, "joint_limits", None)
            if isinstance(jl, dict):
                with self.lock:
                    self.checker.joint_limits(jl)

        def on_human(sample) -> None:
            try:
                m = decode(c.Kind.TRACKER_HAND, sample.payload.to_bytes())
            except WireError:
                return
            with self.lock:
                self.checker.human(m.p, m.t)

        self.subs = [
            self.session.declare_subscriber(c.bridge_command_key(table, agent), on_cmd),
            self.session.declare_subscriber(c.tracker_hand_key(table, human), on_human),
            self.session.declare_subscriber(c.bridge_state_key(table, agent), on_state),
        ]

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
        self.session.close()


def bridge_summary(run_dir: Path, watch: CommandWatch) -> dict[str, object]:
    """The motion-bridge figures of the JSON summary."""
    ck = watch.checker
    out: dict[str, object] = {
        "min_separation_m": ck.min_separation_seen if math.isfinite(ck.min_separation_seen) else None,
        "limit_violations": ck.limit_violations,
        "separation_violations": ck.separation_violations,
        "separation_violation_examples": ck.examples,
        "commands_checked": ck.samples - ck.unchecked,
        "worst_limit_ratio": {k: round(v, 4) for k, v in ck.worst.items()},
    }
    stats_path = run_dir / "bridge-stats.json"
    stats = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    counters = stats.get("counters", {})
    out["protective_stops"] = counters.get("protective_stops")
    out["watchdog_stops"] = counters.get("watchdog_stops")
    out["tracking_error_p99_m"] = stats.get("tracking_error_p99_m")
    out["tracking_error_max_m"] = stats.get("tracking_error_max_m")
    out["setpoint_gaps_over_100ms"] = stats.get("setpoint_gaps_over_100ms")
    out["setpoint_gap_max_ms"] = stats.get("setpoint_gap_max_ms")
    out["setpoint_gaps_late_in_transit"] = stats.get("setpoint_gaps_late_in_transit")
    loop_keys = ("period_p50_ms", "period_p99_ms", "period_max_ms", "jitter_p99_ms", "missed_share", "scheduling")
    out["bridge_loop"] = {k: stats.get(k) for k in loop_keys}
    # The arm's bound is a figure about the run, not part of it: a driver that cannot be
    # built again here (or records it cannot bound) cost the figure, not the summary.
    try:
        arms = run_arms(run_dir, stats)
        if arms:
            out.update(movement_bounds(read_trials(run_dir / "trials.jsonl"), arms, watch.agent))
    except Exception as e:  # noqa: BLE001
        out["movement_bound_error"] = f"{type(e).__name__}: {e}"
    return out
