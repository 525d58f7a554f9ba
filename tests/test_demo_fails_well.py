"""``papac demo`` and ``papac play`` fail well and say how a run goes.

A bad configuration file ends the command in one line naming the file, the key and the
reason, exit 2, before any child is started; a child that dies is reported with the last
lines of its log; when stderr is a pipe, progress comes as lines (the bar is for a TTY).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest
from netutil import records, wait_for

from papac_net.supervisor import death_report, log_tail


def _papac(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "papac_net.cli", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


BAD_FILES = [
    # (which option, file text, the key named, a word of the reason)
    ("--params", "[agent.speed]\nC_v = 1e9\n", "agent.speed.C_v", "must be <= 10, got 1000000000.0"),
    ("--params", "[agent.heading]\nbogus = 1\n", "agent.heading.bogus", "unknown key"),
    ("--params", "[agent\n", "bad.toml", "not valid TOML"),
    ("--layout", "[protocol]\ntrials_per_block = 1.5\n", "protocol.trials_per_block", "expected an integer"),
    ("--motion-config", "[bridge]\nrate_hz = 5.0\n", "bridge.rate_hz", "must be >= 10, got 5.0"),
    ("--motion-config", "[limits]\nmax_velocity = [2.0, -1.0, 1.0]\n", "limits.max_velocity[y]", "must be > 0"),
]


CASES = [("demo", *b) for b in BAD_FILES] + [("play", *b) for b in BAD_FILES if b[0] != "--motion-config"]


@pytest.mark.parametrize("command,option,text,key,reason", CASES, ids=[f"{c[0]} {c[1]} {c[3]}" for c in CASES])
def test_a_bad_file_is_one_line_exit_2_and_nothing_started(tmp_path, watch, command, option, text, key, reason):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    run = tmp_path / "run"
    extra = ["--driver", "avatar"] if option == "--motion-config" else []
    out = _papac(command, "--out", str(run), "--trials", "2", "--timeout", "60", option, str(bad), *extra)
    watch.add_text(command, out.stdout + out.stderr)
    err = out.stderr.strip().splitlines()
    assert out.returncode == 2, out.stderr
    assert len(err) == 1, out.stderr
    assert err[0].startswith("papac: configuration error: ") and str(bad) in err[0], err
    assert key in err[0] and reason in err[0], err
    # --out may exist (the option checks it can be written), but nothing was put in it: no child, no log.
    assert not run.exists() or not any(run.iterdir()), sorted(p.name for p in run.iterdir())
    assert out.stdout == ""


def test_log_tail_and_death_report(tmp_path):
    log = tmp_path / "agent.log"
    log.write_text("".join(f"line {i}\n" for i in range(50)))
    assert log_tail(log).splitlines() == [f"line {i}" for i in range(30, 50)]
    report = death_report("papac demo", "agent", -9, log).splitlines()
    assert report[0] == f"papac demo: agent died (exit -9); see {log}; its last lines:"
    assert report[1:] == [f"    line {i}" for i in range(30, 50)]
    empty = tmp_path / "empty.log"
    empty.write_text("")
    assert death_report("papac play", "web", 1, empty).endswith("(its log is empty)")
    assert death_report("papac play", "web", 1, tmp_path / "missing.log").endswith("(its log is empty)")


def test_a_dead_child_is_reported_with_its_last_log_lines(tmp_path, watch):
    run = tmp_path / "run"
    watch.add_dir(run)
    p = subprocess.Popen(
        [sys.executable, "-m", "papac_net.cli", "demo", "--trials", "50", "--out", str(run), "--timeout", "300"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
    )
    outputs: list[str] = []

    def stop() -> None:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                outputs.append("".join(p.communicate(timeout=30)))
            except subprocess.TimeoutExpired:
                p.kill()
                outputs.append("".join(p.communicate()))

    watch.add(lambda: [("demo", "".join(outputs))], stop=stop)
    assert wait_for(lambda: (run / "pids.json").exists() and len(records(run / "trials.jsonl")) >= 1, 120)
    pids = json.loads((run / "pids.json").read_text())
    os.kill(pids["tracker"], signal.SIGKILL)
    out, err = p.communicate(timeout=60)
    outputs.append(out + err)
    assert p.returncode == 1, err[-3000:]
    lines = err.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("papac demo: tracker died (exit -9)"))
    assert lines[at].endswith("its last lines:"), lines[at]
    last_logged = (run / "tracker.log").read_text().strip().splitlines()[-1]
    shown = [line[4:] for line in lines[at + 1 : at + 21]]
    assert last_logged in shown, (last_logged, shown)
    assert "measure" in out  # the results table of what was done


def test_progress_lines_when_stderr_is_a_pipe(tmp_path, watch):
    run = tmp_path / "run"
    watch.add_dir(run)
    out = _papac("demo", "--trials", "3", "--seed", "1", "--out", str(run), "--timeout", "300", timeout=360)
    watch.add_text("demo", out.stdout + out.stderr)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = [line for line in out.stderr.splitlines() if line.startswith("papac demo: ") and " of 3 trials" in line]
    assert lines, out.stderr
    assert lines[-1].startswith("papac demo: 3 of 3 trials, ") and "PAPAc picked first" in lines[-1], lines
    assert "\r" not in out.stderr  # no bar redraws in a pipe


def test_sim_and_fidelity_progress_in_a_pipe_only_for_long_runs(watch):
    long = _papac("sim", "--trials", "60", "--seed", "2")
    watch.add_text("sim", long.stdout + long.stderr)
    assert long.returncode == 0, long.stderr
    got = [line.split(",")[0] for line in long.stderr.splitlines()]
    assert got == [f"papac sim: {n} of 60 trials" for n in (10, 20, 30, 40, 50, 60)], long.stderr
    short = _papac("sim", "--trials", "5")
    assert short.returncode == 0 and "of 5 trials" not in short.stderr, short.stderr
    fid = _papac("fidelity", "--trials", "4", "--seeds", "2", "--workers", "1")
    watch.add_text("fidelity", fid.stdout + fid.stderr)
    assert fid.returncode == 0, fid.stderr
    lines = fid.stderr.splitlines()
    assert [line.split(",")[0] for line in lines] == [
        "papac fidelity: 1 of 2 sessions",
        "papac fidelity: 2 of 2 sessions",
    ]
    assert "PAPAc picked first" in lines[-1]


def test_the_shipped_and_default_files_pass_the_check(tmp_path):
    import argparse
    from pathlib import Path

    from papac_net.demo import validate_inputs
    from papac_net.model import ModelParams
    from papac_net.task.layout import default_layout_path
    from papac_net.task.session_info import write_config_copy

    params = tmp_path / "params.toml"
    write_config_copy(params, None, ModelParams())  # the defaults written out, as a run folder keeps them
    motion = Path(__file__).resolve().parent.parent / "deploy" / "motion.toml"
    args = argparse.Namespace(params=params, layout=default_layout_path(), motion_config=motion)
    cfg = validate_inputs(args)
    assert cfg.protocol.blocks * cfg.protocol.trials_per_block == 300
