"""Replaying a recorded session through the motion bridge offline (``python -m bridges.motion.replay``).

The recording is real: ``papac demo --driver sim-arm --record``, every node its own
process over Zenoh on loopback, written by the recorder and read back with the mcap
reader; the replay drives the real ``BridgeCore`` and the MuJoCo arm with it.
"""

import json
import statistics
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    d = tmp_path_factory.mktemp("replay")
    out = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "demo", "--driver", "sim-arm", "--trials", "8", "--seed", "1",
         "--json", "--out", str(d / "run"), "--record", str(d / "run.mcap"), "--timeout", "300"],
        capture_output=True, text=True, timeout=400,
    )  # fmt: skip
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr[-3000:]
    return d / "run.mcap"


def _replay(*args):
    out = subprocess.run(
        [sys.executable, "-m", "bridges.motion.replay", *map(str, args)], capture_output=True, text=True, timeout=300
    )
    assert "Traceback" not in out.stderr, out.stderr
    return out.returncode, [json.loads(line) for line in out.stdout.splitlines()], out.stderr


def test_a_replay_reproduces_the_recorded_commands(recording):
    rc, rows, err = _replay(recording)
    assert rc == 0, err
    trials, total = rows[:-1], rows[-1]
    # Measured: every trial of 8 replayed, the tool point a median 0.1-6 mm from the recorded one.
    assert len(trials) >= 6 and total["trials"] == len(trials), rows
    assert {r["side"] for r in trials} == {"A", "B"}, trials  # the sides switch between the two blocks
    assert all(r["deviation_p50_m"] < 0.02 for r in trials), trials
    assert statistics.median(r["deviation_p50_m"] for r in trials) < 0.005, trials
    held = [r for r in trials if r["held_height_max_m"] is not None]
    assert held, trials  # PAPAc carried in at least one of them (it picks first in about half)
    assert all(abs(r["held_height_p50_m"] - r["recorded_held_height_p50_m"]) < 0.002 for r in held), held
    assert statistics.median(abs(r["held_height_max_m"] - r["recorded_held_height_max_m"]) for r in held) < 0.003, held
    # One trial alone gives the same line.
    rc, again, err = _replay(recording, "--trial", trials[-1]["trial"])
    assert rc == 0 and again[0] == trials[-1], (again, err)


def test_the_replayed_bridge_is_configured_from_its_toml(recording, tmp_path):
    flat = tmp_path / "flat.toml"
    flat.write_text("[bridge]\ntransit_lift_m = 0.0\n")
    _, lifted, _ = _replay(recording)
    rc, level, err = _replay(recording, "--config", flat)
    assert rc == 0, err
    up = {r["trial"]: r["held_height_p50_m"] for r in lifted[:-1]}
    down = {r["trial"]: r["held_height_p50_m"] for r in level[:-1]}
    both = [t for t in up if up[t] is not None and down.get(t) is not None]
    assert both, (lifted, level)
    # The lift carries a held disc about 1 cm up; without it the tool slides on the table.
    assert all(up[t] > 0.007 and down[t] < 0.003 for t in both), (up, down)


def test_bad_input_is_refused_with_a_reason(tmp_path, recording):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a recording at all")
    rc, rows, err = _replay(junk)
    assert rc == 2 and rows == [] and "no setpoints or bridge commands" in err, err
    bad = tmp_path / "bad.toml"
    bad.write_text("[bridge]\ntransit_lift_m = 0.5\n")  # above the bridge's 3 cm
    rc, rows, err = _replay(recording, "--config", bad)
    assert rc == 2 and rows == [] and "transit_lift_m" in err, err
    rc, rows, err = _replay(recording, "--trial", 999)
    assert rc == 1 and rows == [] and "no trial" in err, err
    rc, rows, err = _replay(recording, "--arm", "kuka")
    assert rc == 2 and rows == [] and "--arm kuka" in err, err
