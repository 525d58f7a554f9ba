"""``papac report``: one self-contained HTML page (figures as embedded PNG) and the
figures as PNG files, from a run's trial records and/or a recording (docs/report.md).

RUN_OR_FILE is a records file (``trials.jsonl``), a run folder (``papac demo --out``:
its ``trials.jsonl`` and any ``*.mcap`` in it), a ``papac sim --out`` folder
(``trials.csv``, ``paths.csv``) or a recording (``papac record``; a ``trials.jsonl``
beside it is used too).
"""

from __future__ import annotations

import argparse
import base64
import html
import io
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from papac_net.argtypes import identifier, input_file, int_in, output_dir
from papac_net.report import measures_rows, record_measures
from papac_net.runs import RECORDS_NAME, RunError, RunRecords, load_run
from papac_net.task import load_task_config
from papac_net.task.layout import Layout
from papac_net.wire import contract as c

DPI = 90


@dataclass
class RecordingData:
    """The streams of a recording the report draws (times s from its first message)."""

    agent_state: Any = None  # figures.Series of x_p
    trial_starts: list[float] = field(default_factory=list)
    bridge: Any = None  # figures.Series of separation_m, s_p_m, mode
    counters: dict[str, int] = field(default_factory=dict)


def load_recording(path: Path, agent: str) -> RecordingData:
    """``agent``'s decision state, the trial starts and the motion bridge's safety state
    from a recording (payloads that do not decode are skipped)."""
    from papac_net.figures import Series
    from papac_net.record import reader

    out = RecordingData(Series(), [], Series(), {})
    rec = reader.read(path)
    t0 = rec.messages[0][1].log_time if rec.messages else 0
    last_trial = None
    for t_ns, kind, params, msg in rec.decoded((c.Kind.AGENT_STATE, c.Kind.TASK_STATE, c.Kind.BRIDGE_STATE)):
        t = (t_ns - t0) / 1e9
        if kind is c.Kind.AGENT_STATE and params["id"] == agent:
            out.agent_state.add(t, x_p=msg.x_p)
        elif kind is c.Kind.TASK_STATE:
            if msg.trial != last_trial and msg.trial >= 0:
                out.trial_starts.append(t)
            last_trial = msg.trial
        elif kind is c.Kind.BRIDGE_STATE and params["id"] == agent:
            out.bridge.add(t, separation_m=msg.separation_m, s_p_m=msg.s_p_m, mode=msg.mode)
            out.counters = dict(msg.counters)
    return out


@dataclass
class Inputs:
    records: RunRecords | None
    recording: Path | None


def find_inputs(run: Path, recording: Path | None = None) -> Inputs:
    """What RUN_OR_FILE (and ``--recording``) point at; :class:`RunError` if nothing."""
    run = Path(run)
    records = None
    if run.suffix == ".mcap":
        recording = recording or run
        if (run.parent / RECORDS_NAME).is_file():
            records = load_run(run.parent)
    else:
        records = load_run(run)
        if recording is None and run.is_dir():
            found = sorted(run.glob("*.mcap"))
            recording = found[0] if found else None
    if recording is not None and not Path(recording).is_file():
        raise RunError(f"{recording}: no such recording")
    return Inputs(records, recording)


# Each figure: file stem, title and the paragraph the page shows with it.
TEXT = {
    "measures": (
        "The paper's measures",
        "Share of trials the agent picked up first, how often it passed when it did, and the trial completion "
        "time. Grey: the paper (mean ± SD over pairs); orange: this run, with its 95% confidence interval "
        "(Wilson for shares, Student t for the mean time).",
    ),
    "paths": (
        "Hand paths",
        "Both actors' hands over the table for a sample of trials, coloured by phase: before the disc was "
        "first picked up, carrying it, and after the first pick without it (returning, waiting, resting).",
    ),
    "heatmap": (
        "Where the hands went",
        "How often the hands passed through each 2.5 cm cell over the whole session (log scale), as in the "
        "paper's Fig. 3, with the places of picks (white) and passes (red).",
    ),
    "speed": (
        "Speed profiles",
        "Sub-movements (cut at picks, passes and the first pick) on normalised time, each divided by its peak "
        "speed; right: where the peak fell. The paper: peaks mostly in the first half.",
    ),
    "targets": (
        "Pass rate per target",
        "Of the trials each actor picked up first, the share it passed, per target (0 nearest side A).",
    ),
    "times": ("Trial completion time", "Each completed trial's time over the session, with a running median."),
    "decision": (
        "Pass decision x_p",
        "The agent's pass decision variable (eq 8, from agent/<id>/state): above 0 it passes. Grey lines: trial "
        "starts.",
    ),
    "bridge": (
        "Motion bridge safety",
        "Human-robot separation and the protective separation distance S_p the bridge required, with "
        "protective and watchdog stops (and slowed periods) shaded.",
    ),
}


def build_figures(inputs: Inputs, layout: Layout, agent: str, recording: RecordingData | None = None) -> dict[str, Any]:
    """Figure stem -> matplotlib Figure, for whatever the inputs hold (``recording``:
    the recording already loaded, else it is read here)."""
    from papac_net import figures as f

    figs: dict[str, Any] = {}
    if inputs.records is not None and inputs.records.trials:
        trials = inputs.records.trials
        figs["measures"] = f.fig_measures(record_measures(trials, agent))
        figs["paths"] = f.fig_paths(trials, layout)
        figs["heatmap"] = f.fig_heatmap(trials, layout)
        figs["speed"] = f.fig_speed(trials)
        figs["targets"] = f.fig_targets(trials, layout, agent)
        figs["times"] = f.fig_times(trials)
    if inputs.recording is not None:
        data = recording if recording is not None else load_recording(inputs.recording, agent)
        if data.agent_state.t:
            figs["decision"] = f.fig_decision(data.agent_state, data.trial_starts)
        if data.bridge.t:
            figs["bridge"] = f.fig_bridge(data.bridge)
    return figs


def _png(fig: Any, dpi: int) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def write_report(inputs: Inputs, out: Path, layout: Layout, agent: str = "papac", dpi: int = DPI) -> dict[str, Any]:
    """Write ``out/report.html`` and ``out/<figure>.png`` (``dpi`` dots per inch);
    returns what was written."""
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    data = load_recording(inputs.recording, agent) if inputs.recording is not None else None
    figs = build_figures(inputs, layout, agent, data)
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>papac report</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #999;padding:4px 8px}img{max-width:100%}</style></head><body>",
        "<h1>papac report</h1>",
    ]
    src = []
    if inputs.records is not None:
        src.append(f"trial records {html.escape(str(inputs.records.path))} ({len(inputs.records.trials)} trials)")
    if inputs.recording is not None:
        src.append(f"recording {html.escape(str(inputs.recording))}")
    parts.append(f"<p>{'; '.join(src)}; agent <code>{html.escape(agent)}</code>.</p>")
    if inputs.records is not None and inputs.records.trials:
        rows = measures_rows(record_measures(inputs.records.trials, agent))
        parts.append(
            "<table><tr><th>measure</th><th>human-human</th><th>PAPAc-human</th><th>this run [95% CI]</th></tr>"
        )
        parts += ["<tr>" + "".join(f"<td>{html.escape(x)}</td>" for x in row) + "</tr>" for row in rows]
        parts.append("</table>")
    if data is not None and data.counters:
        counts = ", ".join(f"{html.escape(k)} {v}" for k, v in sorted(data.counters.items()))
        parts.append(f"<p>Motion bridge counters at the end of the recording: {counts}.</p>")
    written = []
    for stem, fig in figs.items():
        png = _png(fig, dpi)
        plt.close(fig)
        (out / f"{stem}.png").write_bytes(png)
        written.append(f"{stem}.png")
        title, text = TEXT[stem]
        b64 = base64.b64encode(png).decode()
        parts.append(f"<h2>{html.escape(title)}</h2><p>{html.escape(text)}</p>")
        parts.append(f"<img alt='{html.escape(title)}' src='data:image/png;base64,{b64}'>")
    parts.append("</body></html>")
    (out / "report.html").write_text("\n".join(parts), encoding="utf-8")
    return {"html": str(out / "report.html"), "figures": written}


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, metavar="RUN_OR_FILE", help="records file, run folder, sim --out folder or .mcap")
    p.add_argument("--out", type=output_dir, required=True, metavar="DIR", help="write report.html and the PNGs here")
    p.add_argument("--recording", type=input_file, default=None, help="an MCAP recording of the run (papac record)")
    p.add_argument("--agent", type=identifier, default="papac", help="the agent's id in the records (default: papac)")
    p.add_argument(
        "--layout",
        type=Path,
        default=None,
        help="layout TOML (default: the run folder's layout.toml, else the shipped one)",
    )
    p.add_argument("--dpi", type=int_in(20, 600), default=DPI, help=f"resolution of the figures (default {DPI})")


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    try:
        inputs = find_inputs(args.run, args.recording)
    except RunError as e:
        raise SystemExit(f"error: {e}") from None
    agent = c.validate_id(args.agent, "agent")
    layout_file = args.layout
    if layout_file is None:  # a run folder keeps a copy of the layout it ran with (session.json's neighbour)
        beside = (Path(args.run) if Path(args.run).is_dir() else Path(args.run).parent) / "layout.toml"
        layout_file = beside if beside.is_file() else None
    res = write_report(inputs, args.out, load_task_config(layout_file).layout, agent, args.dpi)
    res["seconds"] = round(time.perf_counter() - t0, 2)
    print(json.dumps(res))
    return 0
