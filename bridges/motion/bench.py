"""Measurements of the motion bridge: step cost, smoother cost, and the sim arm's figures.

Kept out of the library modules, which stay free of timing loops.  Every p50/p99 here
(and in the node's ``--stats``) is numpy's: ``np.median`` and ``np.percentile`` with its
default linear interpolation, through :func:`percentile`.

    python -m bridges.motion.bench [core|smoother|sim-arm|reach|track|joint|pace]

``core`` (the default) prints one JSON line from :func:`measure_step_cost`; ``smoother``
the per-stage cost of stopping + monitor + smoother; ``sim-arm``, ``reach`` and
``track`` the simulated arm's figures for docs/drivers.md; ``joint`` the joint-space
smoother's step cost with and without its wind-up cap (docs/safety.md); ``pace``
PAPAc's reach and carry times alone at the table, the model's own and each simulated
arm's (``bridges.motion.pace``, docs/fidelity.md).
"""

from __future__ import annotations

import json
import math
import platform
import sys
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from bridges.motion.bridge import BridgeConfig, BridgeCore, Mode
from bridges.motion.limits import MotionLimits
from bridges.motion.separation import HumanVelocityFilter, SeparationConfig, SeparationMonitor, SsmState
from bridges.motion.smoother import Smoother
from bridges.motion.vec import Vec3


def percentile(values: Iterable[float], q: float) -> float:
    """The ``q``-th percentile (``q`` in [0, 100]) of ``values`` by ``np.percentile``; NaN when empty."""
    a = np.asarray(values, dtype=float)
    return float(np.percentile(a, q)) if a.size else math.nan


def _summary_us(ns: Sequence[int]) -> dict[str, float]:
    """Median, p99 and max (microseconds) of durations in nanoseconds."""
    return {"median_us": percentile(ns, 50) / 1000.0, "p99_us": percentile(ns, 99) / 1000.0, "max_us": max(ns) / 1000.0}


# --------------------------------------------------------------------- the whole loop


def bench_loop(seconds: float = 30.0, driver: str = "sim-arm") -> dict[str, object]:
    """The motion bridge's 1 kHz loop while the whole demo runs (``--driver``), ``seconds``
    long; plus the cost of one bridge-core step (ruckig + separation) in this process."""
    import signal
    import subprocess
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory(prefix="papac-bench-loop-") as tmp:
        run = Path(tmp)
        demo = subprocess.Popen(
            [sys.executable, "-m", "papac_net.cli", "demo", "--driver", driver, "--trials", "1000", "--out", str(run)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            deadline = time.monotonic() + 60
            while not (run / "pids.json").exists() and time.monotonic() < deadline:
                time.sleep(0.2)
            time.sleep(seconds + 3.0)  # ~3 s of start-up (imports, discovery) are not the loop's
        finally:
            demo.send_signal(signal.SIGINT)
            demo.wait(60)
        stats = json.loads((run / "bridge-stats.json").read_text())
    core = measure_step_cost()
    return {
        "bench": "loop",
        "driver": driver,
        "seconds": seconds,
        **{
            k: stats[k]
            for k in (
                "periods",
                "rate_hz",
                "period_p50_ms",
                "period_p99_ms",
                "period_max_ms",
                "jitter_p99_ms",
                "lateness_p99_ms",
                "missed_share",
                "loop_work_p50_us",
                "loop_work_p99_us",
                "setpoint_to_command_p50_ms",
                "setpoint_to_command_p99_ms",
                "tracking_error_p99_m",
            )
        },
        "core_step": core,
        "goal": {"jitter_p99_ms": 0.25, "missed_share": 0.001},
    }


# --------------------------------------------------------------------- the bridge core


def measure_step_cost(n: int = 20000) -> dict[str, Any]:
    """Time ``BridgeCore.step`` at the default 1 kHz with a human present.

    ``n`` periods of a hand following a 120 Hz setpoint stream along a Lissajous path over
    the table (about 1.5 m/s peak), next to a human hand sampled at 120 Hz that approaches
    and withdraws, so that tracking, slowed and protective-stop periods all occur.  The
    clock is simulated (one period per step); only the step call itself is timed.
    Returns median/p99/max in microseconds, the median cost of the two offer calls, and
    the periods spent per mode.
    """
    cfg = BridgeConfig()
    core = BridgeCore(MotionLimits(), SeparationConfig(loop_period_s=cfg.dt), cfg, (0.3, 0.42, 0.1))
    clock = time.perf_counter_ns
    steps: list[int] = []
    offers: list[int] = []
    modes = {m.value: 0 for m in Mode}
    t0, dt, every = 1000.0, cfg.dt, round(cfg.rate_hz / 120.0)
    for k in range(n):
        t = k * dt
        now = t0 + t
        if k % every == 0:
            sp = (0.3 * math.cos(5.0 * t), 0.42 + 0.3 * math.sin(7.0 * t), 0.1 + 0.05 * math.sin(3.0 * t))
            sv = (-1.5 * math.sin(5.0 * t), 2.1 * math.cos(7.0 * t), 0.15 * math.cos(3.0 * t))
            h = (0.7 + 0.5 * math.cos(0.8 * t), 0.42, 0.1)
            a = clock()
            core.offer_setpoint(now, sp, sv)
            core.offer_human(now, h)
            offers.append(clock() - a)
        a = clock()
        cmd = core.step(now)
        steps.append(clock() - a)
        modes[cmd.mode.value] += 1
    return {
        "what": "BridgeCore.step, 1 kHz, human present",
        "n": n,
        **_summary_us(steps),
        "offer_pair_median_us": percentile(offers, 50) / 1000.0,
        "periods_per_mode": modes,
        "counters": {k: v for k, v in core.counters.items() if v and not k.startswith("periods")},
    }


# --------------------------------------------------------------------- the smoother


def measure_smoother_cost(n: int = 20000, dt: float = 0.001) -> dict[str, dict[str, float]]:
    """Time the per-period work of the motion bridge: stopping + monitor + step.

    Runs ``n`` periods of a hand following a moving setpoint (a 0.3 m Lissajous path at
    about 1.5 m/s peak) next to a simulated human hand that approaches and withdraws, so
    that tracking, slowed, braking and resuming periods all occur.  Returns, for each of
    "stopping", "monitor", "step" and "total", the median, p99 and max in microseconds.
    """
    smoother = Smoother(MotionLimits(), dt)
    monitor = SeparationMonitor(SeparationConfig(loop_period_s=dt), smoother.limits)
    filt = HumanVelocityFilter()
    smoother.reset((0.3, 0.0, 0.1))
    samples: dict[str, list[int]] = {"stopping": [], "monitor": [], "step": [], "total": []}
    states = {s.name: 0 for s in SsmState}
    clock = time.perf_counter_ns
    last_sample_t = -1.0
    for k in range(n):
        t = k * dt
        target = (0.3 * math.cos(5.0 * t), 0.3 * math.sin(7.0 * t), 0.1 + 0.05 * math.sin(3.0 * t))
        target_v = (-1.5 * math.sin(5.0 * t), 2.1 * math.cos(7.0 * t), 0.15 * math.cos(3.0 * t))
        # Human hand: oscillates between 1.2 m and 0.3 m from the table centre, 120 Hz, 40 ms old.
        sample_t = math.floor((t - 0.04) * 120.0) / 120.0
        h = (0.75 + 0.45 * math.cos(0.8 * sample_t), 0.2, 0.1)
        if sample_t != last_sample_t:
            filt.update(sample_t, h)
            last_sample_t = sample_t
        t0 = clock()
        stop = smoother.stopping()
        t1 = clock()
        p, v, _ = smoother.state
        decision = monitor.step(p, v, h, filt.velocity, t - sample_t, stop.time_s, stop.distance_m)
        t2 = clock()
        if decision.state is SsmState.PROTECTIVE_STOP:
            smoother.brake()
        else:
            smoother.step(target, target_v, decision.v_scale)
        t3 = clock()
        states[decision.state.name] += 1
        samples["stopping"].append(t1 - t0)
        samples["monitor"].append(t2 - t1)
        samples["step"].append(t3 - t2)
        samples["total"].append(t3 - t0)
    result: dict[str, dict[str, float]] = {name: _summary_us(xs) for name, xs in samples.items()}
    result["periods_per_state"] = {name: float(c) for name, c in states.items()}
    return result


def _print_smoother_cost() -> None:
    import ruckig

    print(
        f"ruckig {getattr(ruckig, '__version__', '?')}, Python {platform.python_version()}, "
        f"{platform.processor() or platform.machine()}"
    )
    cost = measure_smoother_cost()
    states = cost.pop("periods_per_state")
    for name, row in cost.items():
        print(
            f"{name:9s} median {row['median_us']:7.2f} us   p99 {row['p99_us']:7.2f} us   max {row['max_us']:8.2f} us"
        )
    print("periods per monitor state:", {k: int(v) for k, v in states.items()})


# --------------------------------------------------------------------- the simulated arm (docs/drivers.md)


def _min_jerk(p0: Sequence[float], p1: Sequence[float], duration: float, dt: float) -> list[Vec3]:
    """Minimum-jerk positions from p0 to p1 (m) sampled every dt (s), excluding p0."""
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    n = max(1, round(duration / dt))
    s = np.arange(1, n + 1) / n
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    return [tuple(a + (b - a) * k) for k in blend]


def sim_arm_cost(repeats: int = 3) -> None:
    """Wall-clock cost of command() + actual() at 1 kHz over a rest -> disc -> target -> rest tour."""
    from bridges.motion.drivers.sim_arm import REST_A, SimArm

    tour = [REST_A, (-0.05, 0.62, 0.08), (-0.6, 0.5, 0.02), (0.6, 0.7524, 0.02), REST_A]
    setpoints = [p for a, b in zip(tour, tour[1:]) for p in _min_jerk(a, b, 2.0, 0.001)]
    arm, zero = SimArm("A"), (0.0, 0.0, 0.0)
    arm.start()
    samples = []
    for _ in range(repeats + 1):  # the first pass warms caches up and is dropped
        lap = []
        for p in setpoints:
            t0 = time.perf_counter_ns()
            arm.command(p, zero, zero)
            arm.actual()
            lap.append(time.perf_counter_ns() - t0)
        samples.extend(lap)
    us = np.array(samples[len(setpoints) :]) / 1e3
    print(
        f"command()+actual(): n={us.size}  median {np.median(us):.1f} us  "
        f"p99 {np.percentile(us, 99):.1f} us  max {us.max():.1f} us"
    )


def measure_joint_smoother_cost(repeats: int = 3) -> dict[str, dict[str, float]]:
    """Cost of ``JointSmoother.step`` (us) at 1 kHz on each simulated arm, with the joints'
    wind-up cap and, as the baseline in the same run, without it.

    The stream: 120 Hz setpoints with their velocities over the task's tour (rest ->
    disc -> target -> pass cluster -> rest, 0.8 s minimum-jerk legs), sharp enough at
    each turn for the cap to bind.  ``ratio``: the capped median and p99 over the baseline's.
    """
    from bridges.motion.drivers.sim_arm import REST_A, SimArm
    from bridges.motion.drivers.sim_panda import SimPanda
    from bridges.motion.joint_smoother import JointSmoother

    class Uncapped(JointSmoother):
        def _reachable_speed(self, i: int, goal: float, w: float) -> float:
            return math.inf

    tour = [REST_A, (-0.6, 0.418, 0.0), (0.6, 0.418, 0.0), (0.33, 0.53, 0.0), REST_A]
    stream: list[tuple[Vec3, Vec3]] = []
    for a, b in zip(tour, tour[1:]):
        pts = [tuple(a)] + _min_jerk(a, b, 0.8, 1 / 120)
        stream += [(q, tuple((y - x) * 120 for x, y in zip(p, q))) for p, q in zip(pts, pts[1:])]
    out: dict[str, dict[str, float]] = {}
    for arm_cls in (SimArm, SimPanda):
        rows: dict[str, dict[str, float]] = {}
        for label, cls in (("capped", JointSmoother), ("uncapped", Uncapped)):
            samples: list[int] = []
            for lap in range(repeats + 1):  # the first lap warms caches up and is dropped
                sm = cls(arm_cls("A"), dt=0.001)
                sm.reset(stream[0][0])
                for k in range(len(stream) * 1000 // 120):
                    p, v = stream[k * 120 // 1000]
                    t0 = time.perf_counter_ns()
                    sm.step(p, v, 1.0)
                    if lap:
                        samples.append(time.perf_counter_ns() - t0)
            row = _summary_us(samples)
            out[f"{arm_cls.__name__} {label}"] = row
            rows[label] = row
        out[f"{arm_cls.__name__} ratio"] = {
            q: rows["capped"][f"{q}_us"] / rows["uncapped"][f"{q}_us"] for q in ("median", "p99")
        }
    return out


def sim_arm_reach() -> None:
    """Per task point (side A): distance from the base axis, elbow bend, error after a 2 s move + 1 s."""
    from bridges.motion.drivers.sim_arm import BASE_POSE_A, TOOL_LENGTH, SimArm

    points = {f"disc y={y:.3f}": (-0.6, y) for y in (0.2787, 0.418, 0.5573)}
    points |= {f"target y={y}": (0.6, y) for y in (0.0836, 0.2508, 0.418, 0.5852, 0.7524)}
    points |= {f"rest A ({x}, {y})": (x, y) for x in (0.1, 0.3, 0.5) for y in (0.05, 0.15, 0.25)}
    points |= {f"pass ({x}, {y})": (x, y) for x, y in ((0.33, 0.53), (0.33, 0.14))}
    bx, by, _ = BASE_POSE_A
    print(f"base ({bx}, {by}); tool {TOOL_LENGTH} m; error after a 2 s min-jerk move from rest plus 1 s")
    for name, (x, y) in points.items():
        row = [f"{name:24s} r={math.hypot(x - bx, y - by):.3f} m"]
        for z in (0.0, 0.15):
            arm = SimArm("A")
            arm.start()
            for p in _min_jerk(arm.actual(), (x, y, z), 2.0, arm.period_s) + [(x, y, z)] * 1000:
                arm.command(p, (0, 0, 0), (0, 0, 0))
            err = math.dist(arm.actual(), (x, y, z))
            row.append(f"z={z}: elbow {math.degrees(arm.q[2]):5.1f} deg, err {err * 1e3:.3f} mm")
        print("  ".join(row))


def sim_arm_tracking() -> None:
    """Tracking error (actual after the step vs the setpoint) on the tests' two moves."""
    from bridges.motion.drivers.sim_arm import REST_A, SimArm, mirror

    tour = [REST_A, (-0.05, 0.62, 0.08), (-0.6, 0.5, 0.02), (0.6, 0.7524, 0.02)]
    straight = [REST_A, (-0.6, 0.418, 0.02)]
    cases = [
        ("tour via the far side, legs 1.5/1.5/2.4 s", tour, [1.5, 1.5, 2.4]),
        ("straight rest -> disc in 1 s", straight, [1.0]),
    ]
    for side in ("A", "B"):
        for period in (0.001, 0.004):
            for label, points, legs in cases:
                arm = SimArm(side, period_s=period)
                arm.start()
                points = points if side == "A" else [mirror(p) for p in points]
                errors, tilt = [], 0.0
                for (a, b), duration in zip(zip(points, points[1:]), legs):
                    for p in _min_jerk(a, b, duration, period):
                        arm.command(p, (0, 0, 0), (0, 0, 0))
                        errors.append(math.dist(arm.actual(), p))
                        tilt = max(tilt, math.degrees(math.acos(min(1.0, -arm.tool_axis()[2]))))
                mm = np.array(errors) * 1e3
                print(
                    f"side {side} {period * 1e3:.0f} ms {label:42s} p50 {np.median(mm):7.2f}  "
                    f"p99 {np.percentile(mm, 99):7.2f}  max {mm.max():7.2f} mm  tilt <= {tilt:.2f} deg"
                )


def _print_pace() -> None:
    from bridges.motion.pace import measure_pace

    print(json.dumps(measure_pace()))


def main(argv: Sequence[str]) -> None:
    """Run the measurement ``argv[0]`` names (default ``core``) and print its figures."""
    what = argv[0] if argv else "core"
    {
        "core": lambda: print(json.dumps(measure_step_cost())),
        "smoother": _print_smoother_cost,
        "sim-arm": sim_arm_cost,
        "reach": sim_arm_reach,
        "track": sim_arm_tracking,
        "joint": lambda: print(json.dumps(measure_joint_smoother_cost())),
        "pace": _print_pace,
    }[what]()


if __name__ == "__main__":
    main(sys.argv[1:])
