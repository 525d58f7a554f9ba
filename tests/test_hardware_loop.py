"""The simulated hardware loop CI runs: task, simulated-human tracker bridge, agent and
motion bridge with the MuJoCo arm, each its own process over Zenoh on loopback."""

import json
import subprocess
import sys


def test_sim_arm_loop_30_trials_no_limit_or_separation_violation(tmp_path):
    # 32 trials asked, >= 30 must complete: a trial the arm cannot finish within the
    # task's 20 s (docs/fidelity.md, bridge section) is recorded, not hidden; the safety
    # figures below must hold for every one of them.
    out = subprocess.run([sys.executable, "-m", "papac_net.cli", "demo", "--driver", "sim-arm", "--trials", "32",
                          "--seed", "2", "--json", "--out", str(tmp_path / "run"), "--timeout", "900"],
                         capture_output=True, text=True, timeout=960)
    assert out.returncode in (0, 1) and "died" not in out.stderr, out.stderr[-3000:] + out.stdout[-2000:]
    s = json.loads(out.stdout.strip().splitlines()[-1])
    assert s["trials_completed"] >= 30, s
    # Checked by the demo's own subscriber on bridge/<id>/command, independent of the bridge.
    assert s["commands_checked"] > 30 * 1000
    assert s["limit_violations"] == 0
    assert s["separation_violations"] == 0
    assert s["min_separation_m"] is not None and s["tracking_error_p99_m"] is not None
    assert s["restarts"] == {"task": 0, "agent": 0, "tracker": 0, "bridge": 0}
