"""``papac bench tables``: many tables through one router, latency and CPU per table count.

For each count N of ``--tables`` (e.g. ``1,2,4,8``) a fresh ``papac router`` and N trios
(``papac task``, ``papac agent``, ``papac tracker-bridge --source sim``), each trio on its
own table ``bench<k>``, every node a client of the router, run for ``--seconds`` of
measurement after a warm-up (every table's agent answering its tracker).  One JSON line
per count:

- **setpoint latency** per table, p50/p99 (ms): for each tracker sample that a setpoint
  names as its source (the setpoint's ``src_seq``), the time from the sample's publish
  stamp (``t`` of its envelope, the tracker's wall clock) to the arrival, at an
  observer session that is itself a client of the router, of the first setpoint naming
  it (the observer's wall clock; one host, one clock).  It includes two passes through
  the router, the agent's work and the observer's own callback and, with the agents'
  default ``--trigger rate``, the agent's wait for its next 120 Hz tick (up to 8.3 ms,
  about half of that on average); ``--trigger sample`` runs the agents with
  ``--trigger sample`` (a setpoint also on every sample, at once), which leaves the
  tick out and shows what the network adds;
- **CPU** of all the processes (the router and the 3N nodes; the observer, in this
  process, is reported on its own): user + system seconds from ``/proc/<pid>/stat``
  over the window, per second of the window.  The networked loop runs in real time,
  so that is CPU seconds per simulated second; also per table, by role, and as a share
  of the machine's cores (1.0: every core busy, i.e. saturated);
- the whole host's busy share over the window (``/proc/stat``, whoever used it) and each
  tracker's sample rate as the observer heard it (120 Hz unless the machine starves it),
  so that figures taken on a machine saturated by this bench, or by anything else, say
  so.

``--network NAME`` (repeatable) chooses how the router and the clients are configured
(:data:`NETWORKS`); with several, each count is measured under each in turn in the same
run, so their figures see the same machine.  ``plain`` is the loopback TCP router of
deploy/zenoh-router.json5 and deploy/zenoh-client.json5; ``secure`` a router with mutual
TLS and access control on loopback, certificates made for the run (:class:`SecureNetwork`).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from papac_net.sim import jsonable
from papac_net.supervisor import Child, Supervisor, free_port, papac_argv
from papac_net.wire import contract as c
from papac_net.wire import session as ws
from papac_net.wire.codec import WireError, decode

AGENT_ID, HUMAN_ID = "papac", "human"
ROLES = ("task", "agent", "tracker")
#: At most this many tables in one run (3 processes each).
MAX_TABLES = 64
#: How long every table's agent has to start answering its tracker (s).
WARMUP_S = 120.0


def table_counts(text: str) -> list[int]:
    """``--tables``: comma-separated table counts, each 1..MAX_TABLES (argparse type)."""
    out = []
    for part in text.split(","):
        try:
            n = int(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be comma-separated integers, got {text!r}") from None
        if not 1 <= n <= MAX_TABLES:
            raise argparse.ArgumentTypeError(f"each count must be 1..{MAX_TABLES}, got {n} in {text!r}")
        out.append(n)
    return out


class Network:
    """How the router and its clients are configured for one measurement.

    Subclass and register in :data:`NETWORKS` to measure another deployment (e.g. a
    TLS router with access control) beside the plain one: ``router_argv`` is the
    router child's ``papac`` command line, ``node_args`` the Zenoh options of one node
    (``role`` task|agent|tracker on ``table``), ``observer`` the bench's own session.
    ``setup(tables)`` runs before anything starts (certificates, files) in ``workdir``.
    """

    name = "plain"

    def __init__(self, workdir: Path, port: int) -> None:
        self.workdir, self.port = workdir, port

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    def setup(self, tables: list[str]) -> None:
        """Nothing to prepare for plain TCP."""

    def router_argv(self) -> list[str]:
        return papac_argv("router", "--listen", self.endpoint)

    def node_args(self, table: str, role: str) -> list[str]:
        return ["--zenoh-config", str(ws.CLIENT_CONFIG), "--connect", self.endpoint]

    def observer(self) -> zenoh.Session:
        return ws.open_session(str(ws.CLIENT_CONFIG), connect=[self.endpoint])


class SecureNetwork(Network):
    """The router with mutual TLS and default-deny access control (``papac certs``'s
    files, docs/deploy.md), every node a client with its own certificate.

    One identity per role serves every table (``task-table``, ``agent-papac``,
    ``tracker-human``; the observer is ``viewer-recorder``): the router's access
    control is the union of each table's generated rules, so each role may publish its
    own keys on every bench table, and nothing else.  The files go in ``workdir/certs``.
    """

    name = "secure"

    def _nodes(self) -> list[Any]:
        from papac_net.secure.certs import NodeId

        return [
            NodeId("task", "table"),
            NodeId("agent", AGENT_ID),
            NodeId("tracker", HUMAN_ID),
            NodeId("viewer", "recorder"),
        ]

    @property
    def certs(self) -> Path:
        return self.workdir / "certs"

    def setup(self, tables: list[str]) -> None:
        from papac_net.secure import acl, configs
        from papac_net.secure.cli import ROUTER, generations, issue_all

        nodes = self._nodes()
        issue_all(self.certs, nodes, tables[0], self.port, [])
        gens = generations(self.certs)  # only a node's current certificate has rights
        rules, subjects, policies = [], {}, []
        for table in tables:  # one table's rules per table, ids made unique by the table
            ac = acl.access_control(table, nodes, gens)
            rules += [{**r, "id": f"{table}-{r['id']}"} for r in ac["rules"]]
            subjects.update({sub["id"]: sub for sub in ac["subjects"]})
            policies += [
                {**pol, "id": f"{table}-{pol['id']}", "rules": [f"{table}-{r}" for r in pol["rules"]]}
                for pol in ac["policies"]
            ]
        merged = {**ac, "rules": rules, "subjects": list(subjects.values()), "policies": policies}
        listen = [configs.tls_endpoint("127.0.0.1", self.port)]
        configs.write(
            self.certs / f"{ROUTER.cn}.json5",
            configs.router_config(ROUTER, listen, merged),
            f"papac bench tables: a secure router for {len(tables)} bench tables (mutual TLS, default deny).",
        )

    def router_argv(self) -> list[str]:
        from papac_net.secure.cli import ROUTER

        return papac_argv("router", "--zenoh-config", str(self.certs / f"{ROUTER.cn}.json5"))

    def node_args(self, table: str, role: str) -> list[str]:
        cn = {"task": "task-table", "agent": f"agent-{AGENT_ID}", "tracker": f"tracker-{HUMAN_ID}"}[role]
        return ["--zenoh-config", str(self.certs / f"{cn}.json5")]

    def observer(self) -> zenoh.Session:
        return ws.open_session(str(self.certs / "viewer-recorder.json5"))


#: ``--network`` names -> the :class:`Network` class they measure.
NETWORKS: dict[str, type[Network]] = {"plain": Network, "secure": SecureNetwork}


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (None once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            stat = fh.read()
    except OSError:
        return None
    # comm (field 2) may hold spaces and parentheses: split after its last ')'.
    fields = stat[stat.rindex(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _host_ticks() -> tuple[int, int]:
    """(busy, total) CPU ticks of the whole host so far, all cores (``/proc/stat``)."""
    with open("/proc/stat") as fh:
        ticks = [int(x) for x in fh.readline().split()[1:]]
    idle = ticks[3] + (ticks[4] if len(ticks) > 4 else 0)  # idle + iowait
    return sum(ticks) - idle, sum(ticks)


def _figures(ms: list[float]) -> dict[str, float | int | None]:
    if not ms:
        return {"p50_ms": None, "p99_ms": None, "n": 0}
    return {
        "p50_ms": round(statistics.median(ms), 3),
        "p99_ms": round(float(np.percentile(ms, 99)), 3),
        "n": len(ms),
    }


@dataclass
class _Table:
    """One table's samples and setpoints as the observer hears them (callback threads)."""

    name: str
    published: dict[int, float] = field(default_factory=dict)  # sample seq -> its t (s)
    answered: dict[int, float] = field(default_factory=dict)  # sample seq -> first setpoint naming it (s)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_sample(self, sample: Any) -> None:
        try:
            msg = decode(c.Kind.TRACKER_HAND, sample.payload.to_bytes())
        except WireError:
            return
        with self.lock:
            self.published[msg.seq] = msg.t

    def on_setpoint(self, sample: Any) -> None:
        now = time.time()
        try:
            src = decode(c.Kind.AGENT_SETPOINT, sample.payload.to_bytes()).src_seq
        except WireError:
            return
        if src >= 0:
            with self.lock:
                self.answered.setdefault(src, now)

    def clear(self) -> None:
        with self.lock:
            self.published.clear()
            self.answered.clear()

    def latencies_ms(self) -> list[float]:
        with self.lock:
            return [(self.answered[s] - t) * 1e3 for s, t in self.published.items() if s in self.answered]


def _children(net: Network, tables: list[str], logs: Path, trigger: str = "rate") -> list[Child]:
    kids = [Child("router", net.router_argv(), logs / "router.log")]
    for k, table in enumerate(tables):
        common = ["--table", table]
        task = ["task", *common, *net.node_args(table, "task"), "--records", str(logs / f"{table}-trials.jsonl")]
        task += ["--trials", "1000", "--seed", str(k), "--agent", AGENT_ID, "--actor", HUMAN_ID, "--no-session-file"]
        task += ["--new-session"]
        agent = ["agent", *common, *net.node_args(table, "agent"), "--id", AGENT_ID, "--actor", HUMAN_ID]
        agent += ["--seed", str(3 * k + 1), "--log-dir", str(logs), "--trigger", trigger]
        tracker = ["tracker-bridge", *common, *net.node_args(table, "tracker"), "--source", "sim"]
        tracker += ["--actor", HUMAN_ID, "--agent", AGENT_ID, "--seed", str(3 * k + 2)]
        for role, argv in zip(ROLES, (task, agent, tracker), strict=True):
            kids.append(Child(f"{table}-{role}", papac_argv(*argv), logs / f"{table}-{role}.log"))
    return kids


class BenchError(RuntimeError):
    """A child died or a table never answered; the message says which, with its log's end."""


def measure(net: Network, n: int, seconds: float, logs: Path, trigger: str = "rate") -> dict[str, Any]:
    """One count: ``n`` trios through one router under ``net``, measured ``seconds`` s;
    ``trigger``: the agents' ``--trigger``."""
    tables = [f"bench{k}" for k in range(n)]
    logs.mkdir(parents=True, exist_ok=True)
    net.setup(tables)
    kids = _children(net, tables, logs, trigger)
    sup = Supervisor(f"papac bench tables ({net.name}, {n})", kids, session=None)
    seen = {t: _Table(t) for t in tables}

    def alive() -> None:
        outcome = sup.check()  # a death is reported there, with the end of the child's log
        if outcome is not None:
            raise BenchError(f"{outcome.failed or 'interrupted'}: stopped; logs in {logs}")

    with sup:
        session = net.observer()
        try:
            subs = []
            for t, tab in seen.items():
                subs.append(session.declare_subscriber(c.tracker_hand_key(t, HUMAN_ID), tab.on_sample))
                subs.append(session.declare_subscriber(c.agent_setpoint_key(t, AGENT_ID), tab.on_setpoint))
            deadline = time.monotonic() + WARMUP_S
            while not all(tab.latencies_ms() for tab in seen.values()):
                alive()
                if time.monotonic() > deadline:
                    silent = [t for t, tab in seen.items() if not tab.latencies_ms()]
                    raise BenchError(f"tables {', '.join(silent)} never answered within {WARMUP_S:.0f} s; see {logs}")
                time.sleep(0.2)
            time.sleep(1.0)  # past the start-up transients (imports, discovery)
            pids = {ch.name: ch.proc.pid for ch in kids if ch.proc is not None}
            cpu0 = {name: _cpu_s(pid) for name, pid in pids.items()}
            own0 = time.process_time()
            host0 = _host_ticks()
            for tab in seen.values():
                tab.clear()
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                alive()
                time.sleep(min(0.2, max(0.0, seconds - (time.monotonic() - t0))))
            wall = time.monotonic() - t0
            cpu1 = {name: _cpu_s(pid) for name, pid in pids.items()}
            own = time.process_time() - own0
            host1 = _host_ticks()
            lat = {t: tab.latencies_ms() for t, tab in seen.items()}
            rates = {t: len(tab.published) / wall for t, tab in seen.items()}
            for sub in subs:
                sub.undeclare()
        finally:
            session.close()
    used = {name: cpu1[name] - cpu0[name] for name in pids if cpu0[name] is not None and cpu1[name] is not None}
    by_role = {role: 0.0 for role in ("router", *ROLES)}
    for name, s in used.items():
        by_role[name.rsplit("-", 1)[-1]] += s
    total = sum(used.values())
    cores = os.cpu_count() or 1
    everything = [x for ms in lat.values() for x in ms]
    return {
        "bench": "tables",
        "network": net.name,
        "tables": n,
        "trigger": trigger,
        "seconds": round(wall, 2),
        "latency": "tracker sample publish -> first setpoint naming it, at an observer client",
        "per_table": [{"table": t, **_figures(ms), "samples_per_s": round(rates[t], 1)} for t, ms in lat.items()],
        "all_tables": _figures(everything),
        "cpu_s_per_s": round(total / wall, 3),
        "cpu_s_per_s_per_table": round(total / wall / n, 3),
        "cpu_s_per_s_by_role": {role: round(s / wall, 3) for role, s in by_role.items()},
        "observer_cpu_s_per_s": round(own / wall, 3),
        "cores": cores,
        "machine_share": round((total + own) / wall / cores, 3),
        # Everything on the host, this bench or not: near 1.0 the figures are a starved
        # machine's (the trackers then publish below their 120 Hz, see samples_per_s).
        "host_busy_share": round((host1[0] - host0[0]) / max(1, host1[1] - host0[1]), 3),
        "loadavg_1min_after": round(os.getloadavg()[0], 2),
    }


def bench_tables(
    counts: list[int],
    seconds: float = 20.0,
    networks: list[str] | None = None,
    out: Path | None = None,
    trigger: str = "rate",
) -> Iterator[dict[str, Any]]:
    """One figures dict per (count, network), in order, as each is measured.

    ``out``: where the children's logs and records go (default: a temporary folder,
    kept when a measurement fails so its logs can be read)."""
    networks = networks or ["plain"]
    root = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="papac-bench-tables-"))
    for n in counts:
        for name in networks:
            net = NETWORKS[name](root / f"{name}-{n}", free_port())
            yield measure(net, n, seconds, root / f"{name}-{n}", trigger)


def run_cli(args: argparse.Namespace, emit: Callable[[str], None] = print) -> int:
    """``papac bench tables``: one JSON line per count and network; exit 1 with one line
    if a child dies or a table never answers."""
    try:
        for fig in bench_tables(args.tables, args.seconds, args.network, args.out, args.trigger):
            emit(json.dumps(jsonable(fig)))
    except BenchError as e:
        print(f"papac bench tables: {e}", file=sys.stderr)
        return 1
    return 0
