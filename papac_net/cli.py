"""The ``papac`` command: one subcommand per job."""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed

from papac_net import plugins
from papac_net.argtypes import float_in, input_file, int_in, output_dir
from papac_net.config import ConfigError, load_toml


def _load(args: argparse.Namespace):
    from papac_net.model import ModelParams
    from papac_net.task import load_task_config

    return load_toml(ModelParams, args.params), load_task_config(args.layout)


def _sim_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--partner", choices=("human", "papac"), default="human", help="who PAPAc works with")
    p.add_argument(
        "--agent",
        choices=("papac", "human"),
        default="papac",
        help="what drives the agent's seat (human: two simulated humans, the paper's baseline)",
    )
    p.add_argument(
        "--trials", type=int_in(1), default=None, help="trials in all (default: the layout's protocol, 2 x 150)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the session (targets, noise, decisions)")
    p.add_argument("--layout", type=input_file, default=None, help="layout TOML (default: the shipped one)")
    p.add_argument("--params", type=input_file, default=None, help="model parameters TOML (default: built in)")


#: Runs of at least this many trials print progress lines when stderr is not a terminal.
PROGRESS_MIN_TRIALS = 50


def cmd_sim(args: argparse.Namespace) -> int:
    from papac_net.report import Progress, results_table
    from papac_net.sim import jsonable, run_sim, summarise
    from papac_net.task.record import write_paths_csv, write_trials_csv

    params, cfg = _load(args)
    total = args.trials if args.trials is not None else cfg.protocol.blocks * cfg.protocol.trials_per_block
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, unit="trial", desc="papac sim", file=sys.stderr)
    lines = Progress("papac sim", total, sys.stderr) if bar is None and total >= PROGRESS_MIN_TRIALS else None
    last = [0]

    def progress(n: int) -> None:
        if bar is not None:
            bar.update(n - last[0])
            last[0] = n
        elif lines is not None:
            lines.tick(n)  # run_sim reports only the count: no pick share until the summary

    res = run_sim(
        params, cfg, trials=args.trials, seed=args.seed, partner=args.partner, progress=progress, agent_model=args.agent
    )
    if bar is not None:
        bar.close()
    summary = summarise(res)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_trials_csv(args.out / "trials.csv", res.records)
        write_paths_csv(args.out / "paths.csv", res.records)
    print(results_table(summary))
    if args.out is not None:
        print(f"wrote {args.out / 'trials.csv'} and {args.out / 'paths.csv'}")
    if args.json:
        print(json.dumps(jsonable(summary)))
    return 0 if summary["trials_completed"] == summary["trials_requested"] else 1


def _one_session(job: tuple) -> dict[str, object]:
    from papac_net.sim import run_sim, summarise

    params, cfg, trials, seed, partner, agent = job
    return summarise(run_sim(params, cfg, trials=trials, seed=seed, partner=partner, agent_model=agent))


def cmd_fidelity(args: argparse.Namespace) -> int:
    from papac_net.report import Progress, fidelity_table

    params, cfg = _load(args)
    jobs = [(params, cfg, args.trials, s, args.partner, args.agent) for s in range(args.seed, args.seed + args.seeds)]
    # One line per finished session (and every 30 s) in a log; a bar would be noise there.
    lines = None if sys.stderr.isatty() else Progress("papac fidelity", len(jobs), sys.stderr, every=1, unit="sessions")
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        futures = [ex.submit(_one_session, job) for job in jobs]
        done: list[dict[str, object]] = []
        for fut in as_completed(futures):
            done.append(fut.result())
            if lines is not None:  # the sessions' mean pick share so far
                shares = [float(d["agent_pick_share"]) for d in done if not math.isnan(float(d["agent_pick_share"]))]
                lines.tick(len(done), sum(shares) / len(shares) if shares else math.nan)
        summaries = [f.result() for f in futures]  # in seed order
    print(fidelity_table(summaries))
    if args.json:
        from papac_net.sim import jsonable

        print(json.dumps([jsonable(s) for s in summaries]))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from papac_net import bench

    if args.what == "step":
        out = bench.bench_step()
    elif args.what == "loop":
        out = plugins.load("papac.benches", "loop")(seconds=args.seconds, driver=args.driver)
    elif args.what == "latency":
        from papac_net.bench_latency import bench_latency

        out = bench_latency(samples=args.samples)
    elif args.what == "codec":
        from papac_net.bench_codec import bench_codec

        out = bench_codec()
    elif args.what == "web":
        from papac_net.web.bench import bench_web

        out = bench_web(samples=args.samples if args.samples != DEFAULT_SAMPLES else 1000)
    elif args.what == "record":
        from papac_net.record.bench import bench_record

        out = bench_record(seconds=args.seconds)
    elif args.what == "tables":
        from papac_net.bench_tables import run_cli

        return run_cli(args)  # one line per table count, printed as each is measured
    else:
        out = bench.bench_sim(trials=args.trials, seed=args.seed)
    print(json.dumps(out))
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from papac_net.docs import parameters_markdown

    print(parameters_markdown())
    return 0


DEFAULT_SAMPLES = 6000

#: papac_net's own node-like subcommands: (name, module with add_args and run).
NODE_COMMANDS: tuple[tuple[str, str], ...] = (
    ("task", "papac_net.nodes.task_node"),
    ("agent", "papac_net.nodes.agent_node"),
    ("router", "papac_net.nodes.router"),
    ("demo", "papac_net.demo"),
    ("ctl", "papac_net.nodes.ctl"),
    ("web", "papac_net.web.node"),
    ("play", "papac_net.web.play"),
    ("record", "papac_net.record.node"),
    ("replay", "papac_net.record.replay"),
    ("export", "papac_net.export"),
    ("report", "papac_net.report_html"),
    ("certs", "papac_net.secure.cli"),
)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="papac", description="PAPAc, the pick-and-place agent of Lamb et al. (HAI '17).")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("sim", help="the closed loop in one process (no network)")
    _sim_args(p)
    p.add_argument("--out", type=output_dir, default=None, help="write trials.csv and paths.csv in this folder")
    p.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    p.set_defaults(fn=cmd_sim)

    p = sub.add_parser("fidelity", help="the sim over many seeds, as a markdown table (docs/fidelity.md)")
    _sim_args(p)
    p.add_argument("--seeds", type=int_in(1, 1000), default=10, help="sessions to run, seeds 0..N-1")
    p.add_argument("--workers", type=int_in(1, 64), default=2, help="processes to run them in")
    p.add_argument("--json", action="store_true", help="one JSON line instead of the table")
    p.set_defaults(fn=cmd_fidelity)

    p = sub.add_parser("bench", help="benchmarks: one JSON line of figures")
    p.add_argument(
        "what", choices=("step", "sim", "latency", "loop", "codec", "web", "record", "tables"), help="which benchmark"
    )
    p.add_argument(
        "--seconds", type=float_in(0, 3600, lo_open=True), default=30.0, help="loop and record: how long to measure"
    )
    p.add_argument("--driver", choices=("avatar", "sim-arm"), default="sim-arm", help="loop: the driver")
    p.add_argument(
        "--samples", type=int_in(1, 10**6), default=DEFAULT_SAMPLES, help="latency (6000) and web (1000): samples"
    )
    p.add_argument("--trials", type=int_in(1), default=None, help="sim: trials (default: the protocol's)")
    p.add_argument("--seed", type=int, default=0, help="sim: seed")
    from papac_net.bench_tables import NETWORKS, table_counts

    p.add_argument(
        "--tables", type=table_counts, default="1,2,4,8", help="tables: table counts to measure, e.g. 1,2,4,8"
    )
    p.add_argument(
        "--network",
        choices=tuple(NETWORKS),
        action="append",
        default=None,
        help="tables: router and client configuration, repeatable to compare in one run (default: plain)",
    )
    p.add_argument(
        "--trigger",
        choices=("rate", "sample"),
        default="rate",
        help="tables: the agents' --trigger (rate: 120 Hz setpoints as deployed; sample: also one per "
        "tracker sample, the latency without the tick's wait)",
    )
    p.add_argument("--out", type=output_dir, default=None, help="tables: folder for the children's logs")
    p.set_defaults(fn=cmd_bench)

    p = sub.add_parser("params", help="print docs/parameters.md, generated from the code")
    p.set_defaults(fn=cmd_params)

    commands = [(name, importlib.import_module(path)) for name, path in NODE_COMMANDS]
    # The bridges (and a lab's own packages) are plug-ins: papac_net never imports them.
    commands += [(name, plugins.load("papac.commands", name)) for name in plugins.names("papac.commands")]
    for name, mod in commands:
        first = (mod.__doc__ or "").strip().splitlines()[0]
        p = sub.add_parser(name, help=first.split(": ", 1)[-1].rstrip("."), description=first)
        mod.add_args(p)
        p.set_defaults(fn=mod.run)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args) or 0)
    except ConfigError as exc:
        print(f"papac: configuration error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("papac: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
