"""papac play: you at the table with PAPAc, in the browser (task, agent and web node).

Starts the task, the agent and ``papac web`` as supervised processes (with ``--driver``
the motion bridge too, and the agent ``--bridged``), prints the page's URL with the
run's token, waits for the session to end (or Ctrl-C) and prints the results table
beside the paper's.  The person's hand is the actor ``human``; the page is its tracker.
``--params`` and ``--layout`` are loaded here first: a bad file ends in one line naming
the key and the reason (exit 2), before any child starts.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import secrets
import sys
import tempfile
from pathlib import Path

from papac_net.argtypes import float_in, identifier, input_file, int_in, output_dir, output_file, port
from papac_net.demo import AGENT_ID, HUMAN_ID, add_driver_args, read_records, read_submovements, validate_inputs
from papac_net.sim import SimResult, summarise
from papac_net.supervisor import Child, Supervisor, free_port, papac_argv

#: How long the web node may take to start serving before the URL is printed anyway (s).
WEB_START_S = 30.0
WEB_UP = re.compile(r"papac web: http://[^\s:]+:(\d+)/")


def _text(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def build_children(args: argparse.Namespace, run_dir: Path, zport: int, token: str) -> list[Child]:
    """task (listening on ``zport``), agent, web node, and the motion bridge with a driver."""
    connect = ["--connect", f"tcp/127.0.0.1:{zport}", "--listen", "tcp/127.0.0.1:0"]
    common = ["--table", args.table]
    layout = ["--layout", str(args.layout)] if args.layout is not None else []
    task = ["task", *common, "--listen", f"tcp/127.0.0.1:{zport}", "--seed", str(args.seed)]
    task += ["--records", str(args.records), "--agent", AGENT_ID, "--actor", HUMAN_ID, *layout]
    if args.trials is not None:
        task += ["--trials", str(args.trials)]
    agent = ["agent", *common, *connect, "--id", AGENT_ID, "--actor", HUMAN_ID, "--seed", str(args.seed * 3 + 1)]
    agent += ["--log-dir", str(run_dir), *layout]
    if args.params is not None:
        agent += ["--params", str(args.params)]
    # --token=... : a URL-safe token may begin with "-", which argparse would read as an option.
    web = ["web", *common, *connect, "--host", args.host, "--port", str(args.port), f"--token={token}"]
    web += ["--actor", HUMAN_ID, "--agent", AGENT_ID, *layout]
    nodes = [("task", task), ("agent", agent), ("web", web)]
    if args.driver != "none":
        agent.append("--bridged")
        bridge = ["motion-bridge", *common, *connect, "--id", AGENT_ID, "--actor", HUMAN_ID, "--driver", args.driver]
        bridge += ["--stats", str(run_dir / "bridge-stats.json"), *layout]
        if getattr(args, "arm", None) is not None:
            bridge += ["--arm", args.arm]
        nodes.append(("bridge", bridge))
    return [Child(name, papac_argv(*argv), run_dir / f"{name}.log") for name, argv in nodes]


def run(args: argparse.Namespace) -> int:
    from papac_net.report import Progress, results_table

    cfg = validate_inputs(args)
    total = args.trials if args.trials is not None else cfg.protocol.blocks * cfg.protocol.trials_per_block
    run_dir = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="papac-play-"))
    run_dir.mkdir(parents=True, exist_ok=True)
    args.records = Path(args.records) if args.records else run_dir / "trials.jsonl"
    args.records.unlink(missing_ok=True)
    (run_dir / f"submovements-{AGENT_ID}.jsonl").unlink(missing_ok=True)
    # --port 0: the web node binds a free port itself and says which (no race with
    # another process for a port chosen here and released).
    token = secrets.token_urlsafe(16)
    children = build_children(args, run_dir, free_port(), token)
    host = "127.0.0.1" if args.host in ("127.0.0.1", "localhost", "::1") else args.host
    done = -1
    progress = None if sys.stderr.isatty() else Progress("papac play", total, sys.stderr)

    def tick() -> None:
        nonlocal done
        recs = read_records(args.records)
        n = len(recs)
        if progress is not None:
            progress.update(recs, AGENT_ID)
        elif n != done:
            done = n
            print(f"papac play: {n} of {total} trials", file=sys.stderr, flush=True)

    sup = Supervisor("papac play", children, timeout=args.timeout, pids_file=run_dir / "pids.json")
    with sup:
        web = sup.child("web")
        # The web node's death is reported by the supervision loop below.
        m = sup.wait_for(lambda: WEB_UP.search(_text(web.log_path)) or web.poll() is not None, WEB_START_S)
        if isinstance(m, re.Match):  # the page is being served: the URL works from now on
            print(f"papac play: open http://{host}:{m.group(1)}/?token={token}", flush=True)
        elif not sup.interrupted and web.poll() is None:
            print(f"papac play: the web node is not serving after {WEB_START_S:.0f} s; see {web.log_path}",
                  file=sys.stderr, flush=True)  # fmt: skip
        print(f"papac play: {total} trials; logs in {run_dir}, records in {args.records}", file=sys.stderr, flush=True)
        outcome = sup.run(tick)
    records = read_records(args.records)
    subs = read_submovements(run_dir / f"submovements-{AGENT_ID}.jsonl")
    res = SimResult(
        args.seed,
        total,
        "papac-person (browser)",
        records,
        {AGENT_ID: subs},
        sup.elapsed(),
        actors=(AGENT_ID, HUMAN_ID),
    )
    summary = summarise(res)
    print(results_table(summary))
    if args.json:
        print(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in summary.items()}))
    if outcome.failed:
        return 1
    return 130 if outcome.interrupted else 0


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=int_in(1), default=None, help="trials in all (default: the protocol's 2 x 150)")
    p.add_argument("--seed", type=int, default=0, help="seed of the session (task and agent)")
    p.add_argument("--port", type=port, default=8000, help="the page's HTTP port (0: a free one)")
    p.add_argument("--host", default="127.0.0.1", help="the page's address (default loopback)")
    add_driver_args(p)
    p.add_argument(
        "--records", type=output_file, default=None, help="trial records, JSON lines (default: in the run dir)"
    )
    p.add_argument("--out", type=output_dir, default=None, help="run directory (logs, records); default: a temp dir")
    p.add_argument("--table", type=identifier, default="play", help="table name: keys are papac/<table>/...")
    p.add_argument("--layout", type=input_file, default=None, help="layout TOML (default: the shipped one)")
    p.add_argument("--params", type=input_file, default=None, help="model parameters TOML (default: built in)")
    p.add_argument("--timeout", type=float_in(0), default=0.0, help="give up after this many seconds (0: never)")
    p.add_argument("--json", action="store_true", help="end with one JSON line of figures")
