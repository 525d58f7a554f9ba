"""``papac demo``: the whole loop on one machine, every node its own process.

Starts the task, the agent and the simulated-human tracker bridge as separate ``papac``
processes talking Zenoh on loopback (the task listens on a free port, the others
connect to it), shows progress from the task's trial records, and prints the same
results table and JSON summary as ``papac sim``.  Ctrl-C stops every child cleanly.  A
child that dies is reported; without ``--restart`` the demo then stops the others and
exits non-zero, with it the child is started again (up to ``--max-restarts`` times); a
restarted task resumes the session from its records (docs/sessions.md).  The run folder
gets ``session.json``, ``layout.toml`` and ``params.toml`` (what ran, with what).
``--record FILE`` adds a recorder child (``papac record``), supervised like the others
and stopped last.  ``--secure`` runs every node as a client of a router child that
requires mutual TLS and applies the table's access control, with certificates made for
the run (papac_net/secure/demo.py, docs/deploy.md).

Every file a child would read (``--params``, ``--layout``, ``--motion-config``) is
loaded here first, so a bad one ends the demo with one line naming the key and the
reason (exit 2) before any child starts.  A child that dies is reported with the last
lines of its log.  When stderr is not a terminal, a progress line replaces the bar.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

from papac_net import plugins
from papac_net.argtypes import float_in, identifier, input_file, int_in, output_dir
from papac_net.config import load_toml
from papac_net.model import ModelParams, SubMovement
from papac_net.nodes.task_node import add_study_args, read_trials
from papac_net.plugins import load
from papac_net.sim import AGENT, SimResult, jsonable, summarise
from papac_net.supervisor import Child, Supervisor, free_port, papac_argv

AGENT_ID, HUMAN_ID = AGENT, "human"


def validate_inputs(args: argparse.Namespace):  # noqa: ANN201 (TaskConfig: imported lazily)
    """Load every configuration file the children would read, in this process.

    Returns the task configuration (layout and protocol).  ConfigError (exit 2 from the
    ``papac`` command, one line naming the file, the key and the reason) for a bad
    ``--params``, ``--layout`` or ``--motion-config``, before anything is started.
    """
    from papac_net.task import load_task_config

    load_toml(ModelParams, getattr(args, "params", None))
    cfg = load_task_config(getattr(args, "layout", None))
    motion_config = getattr(args, "motion_config", None)
    if motion_config is not None:
        # The bridge's configuration class is its plug-in's: papac_net never imports bridges.
        _, default = plugins.load("papac.parameters", "motion")()
        load_toml(type(default), motion_config)
    return cfg


_READ: dict[Path, tuple[tuple[int, int], list]] = {}


def read_records(path: Path) -> list:
    """The trial records in the task's records file (its header and markers skipped).

    Supervisors poll this 5 times a second while the file grows by a record every few
    seconds (and to megabytes of paths in a long session): it is parsed again only when
    its size or modification time changed."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return []
    stamp = (st.st_size, st.st_mtime_ns)
    hit = _READ.get(path)
    if hit is None or hit[0] != stamp:
        hit = _READ[path] = (stamp, read_trials(path))
    return list(hit[1])


def read_submovements(path: Path) -> list[SubMovement]:
    if not path.exists():
        return []
    return [SubMovement(**json.loads(line)) for line in path.read_text().splitlines() if line.strip()]


def build_children(args: argparse.Namespace, run_dir: Path, port: int) -> list[Child]:
    """The node processes: task (listening), agent, tracker bridge, and the motion bridge
    when a driver is asked for."""
    listen, connect = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{port}"
    common = ["--table", args.table]
    task = [
        "task",
        *common,
        "--listen",
        listen,
        "--seed",
        str(args.seed),
        "--records",
        str(run_dir / "trials.jsonl"),
        "--agent",
        AGENT_ID,
        "--actor",
        HUMAN_ID,
        "--no-session-file",
    ]
    if args.trials is not None:
        task += ["--trials", str(args.trials)]
    for name in ("participant", "condition"):
        if getattr(args, name, None) is not None:
            task += [f"--{name}", getattr(args, name)]
    agent = [
        "agent",
        *common,
        "--connect",
        connect,
        "--listen",
        "tcp/127.0.0.1:0",
        "--id",
        AGENT_ID,
        "--actor",
        HUMAN_ID,
        "--seed",
        str(args.seed * 3 + 1),
        "--log-dir",
        str(run_dir),
    ]
    tracker = [
        "tracker-bridge",
        *common,
        "--connect",
        connect,
        "--listen",
        "tcp/127.0.0.1:0",
        "--source",
        "sim",
        "--actor",
        HUMAN_ID,
        "--agent",
        AGENT_ID,
        "--seed",
        str(args.seed * 3 + 2),
    ]
    for extra in (task, agent, tracker):
        if args.layout is not None:
            extra += ["--layout", str(args.layout)]
    if args.params is not None:
        agent += ["--params", str(args.params)]
        tracker += ["--params", str(args.params)]
    nodes = [("task", task), ("agent", agent), ("tracker", tracker)]
    if args.driver != "none":
        agent.append("--bridged")
        bridge = [
            "motion-bridge",
            *common,
            "--connect",
            connect,
            "--listen",
            "tcp/127.0.0.1:0",
            "--id",
            AGENT_ID,
            "--actor",
            HUMAN_ID,
            "--driver",
            args.driver,
            "--stats",
            str(run_dir / "bridge-stats.json"),
        ]
        if args.motion_config is not None:
            bridge += ["--config", str(args.motion_config)]
        if getattr(args, "arm", None) is not None:
            bridge += ["--arm", args.arm]
        if args.layout is not None:
            bridge += ["--layout", str(args.layout)]
        nodes.append(("bridge", bridge))
    if getattr(args, "record", None) is not None:
        # Supervised like the others; run() stops it last, so it hears everything said.
        nodes.append(("recorder", ["record", *common, "--out", str(args.record), "--connect", connect]))
    return [Child(name, papac_argv(*argv), run_dir / f"{name}.log") for name, argv in nodes]


def write_run_info(args: argparse.Namespace, run_dir: Path) -> None:
    """``session.json``, ``layout.toml`` and ``params.toml`` in the run folder."""
    from papac_net.task.layout import default_layout_path
    from papac_net.task.session_info import write_config_copy, write_session_json

    write_config_copy(run_dir / "layout.toml", args.layout or default_layout_path(), None)
    write_config_copy(run_dir / "params.toml", args.params, ModelParams())
    write_session_json(
        run_dir,
        {
            "records": "trials.jsonl",
            "params_file": "params.toml",
            "participant": args.participant,
            "condition": args.condition,
            "seed": args.seed,
        },
    )


def run(args: argparse.Namespace) -> int:
    from papac_net.report import Progress, results_table

    cfg = validate_inputs(args)
    total = args.trials if args.trials is not None else cfg.protocol.blocks * cfg.protocol.trials_per_block
    run_dir = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="papac-demo-"))
    run_dir.mkdir(parents=True, exist_ok=True)
    # A new demo run starts a new session; a restarted task child (below) resumes it.
    (run_dir / "trials.jsonl").unlink(missing_ok=True)
    (run_dir / f"submovements-{AGENT_ID}.jsonl").unlink(missing_ok=True)
    write_run_info(args, run_dir)
    port = free_port()
    children = build_children(args, run_dir, port)
    certs = None
    if args.secure:
        from papac_net.secure import demo as secure_demo

        # Keys only for this run, in a private temporary folder made inside the try below,
        # so that however the run ends the finally removes it.
        certs = secure_demo.certs_dir()
    print(f"papac demo: {total} trials, logs and records in {run_dir}", file=sys.stderr)
    bar = None
    progress = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total + cfg.protocol.practice_trials, unit="trial", desc="papac demo", file=sys.stderr)
    else:
        progress = Progress("papac demo", total, sys.stderr)
    done_count = 0

    def tick() -> None:
        nonlocal done_count
        recs = read_records(run_dir / "trials.jsonl")
        n = len(recs)
        if bar is not None and n != done_count:
            bar.update(n - done_count)
        if progress is not None:
            progress.update(recs, AGENT_ID)
        done_count = n

    watch = None
    sup = Supervisor(
        "papac demo",
        children,
        restart=args.restart,
        max_restarts=args.max_restarts,
        timeout=args.timeout,
        pids_file=run_dir / "pids.json",
        last=("recorder", "router"),  # the router after everyone, so nothing said is lost
    )
    try:
        if certs is not None:
            from papac_net.secure.certs import NodeId

            nodes = {
                "task": NodeId("task", "table"),
                "agent": NodeId("agent", AGENT_ID),
                "tracker": NodeId("tracker", HUMAN_ID),
                "bridge": NodeId("bridge", AGENT_ID),
                "recorder": NodeId("viewer", "recorder"),
            }
            # In place: the supervisor runs this same list.
            children[:] = secure_demo.secure_children(children, nodes, args.table, port, certs, run_dir)
            print(
                f"papac demo: --secure: certificates in {certs} until the demo ends; the experimenter's: "
                f"papac ctl COMMAND --table {args.table} --zenoh-config {secure_demo.ctl_config(certs)}",
                file=sys.stderr,
            )
        with sup:
            if args.driver != "none":
                watch_mod = load("papac.watches", "motion")
                own = secure_demo.watch_config(certs) if certs is not None else None
                watch = watch_mod.CommandWatch(args.table, args.motion_config, port, AGENT_ID, HUMAN_ID, own)
            outcome = sup.run(tick)
    finally:
        if watch is not None:
            watch.close()
        if bar is not None:
            bar.close()
        if certs is not None:
            shutil.rmtree(certs, ignore_errors=True)
    records = read_records(run_dir / "trials.jsonl")
    subs = read_submovements(run_dir / f"submovements-{AGENT_ID}.jsonl")
    res = SimResult(
        args.seed,
        total,
        "papac-human (network)",
        records,
        {AGENT_ID: subs},
        sup.elapsed(),
        actors=(AGENT_ID, HUMAN_ID),
    )
    summary = summarise(res)
    summary["restarts"] = {ch.name: ch.restarts for ch in children}
    if watch is not None:
        summary.update(watch_mod.bridge_summary(run_dir, watch))
    print(results_table(summary))
    if args.json:
        print(json.dumps(jsonable(summary)))
    if outcome.interrupted:
        return 130
    if outcome.failed:
        return 1
    return 0 if summary["trials_completed"] == total else 1


def add_driver_args(p: argparse.ArgumentParser) -> None:
    """``--driver`` and ``--arm``: the motion bridge a supervisor puts in the loop (demo, play)."""
    p.add_argument(
        "--driver",
        choices=("none", *plugins.names("papac.drivers")),
        default="none",
        help="put the motion bridge in the loop with this driver (none: the agent moves its own hand)",
    )
    p.add_argument(
        "--arm",
        type=identifier,
        default=None,
        help="with a simulated-arm driver: which arm, ur5e (the default) or panda (passed to the motion bridge)",
    )


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=int_in(1), default=None, help="trials in all (default: the protocol's 2 x 150)")
    p.add_argument("--seed", type=int, default=0, help="seed of the session (task, agent and simulated human)")
    p.add_argument("--table", type=identifier, default="demo", help="table name: keys are papac/<table>/...")
    p.add_argument("--layout", type=input_file, default=None, help="layout TOML (default: the shipped one)")
    p.add_argument("--params", type=input_file, default=None, help="model parameters TOML (default: built in)")
    p.add_argument(
        "--out", type=output_dir, default=None, help="run folder (records, logs, metadata); default: a temp folder"
    )
    p.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    p.add_argument("--restart", action="store_true", help="restart children that die")
    p.add_argument("--max-restarts", type=int_in(0, 1000), default=5, help="with --restart: per child, at most")
    add_study_args(p)
    p.add_argument(
        "--record", type=Path, default=None, metavar="FILE", help="also run `papac record` into FILE (a child)"
    )
    p.add_argument("--timeout", type=float_in(0), default=0.0, help="give up after this many seconds (0: never)")
    add_driver_args(p)
    p.add_argument("--motion-config", type=input_file, default=None, help="motion bridge TOML")
    p.add_argument(
        "--secure",
        action="store_true",
        help="through a router requiring mutual TLS, with access control: certificates made for this run "
        "(docs/deploy.md)",
    )
