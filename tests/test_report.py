"""``papac report``: every figure from real data, labelled and not blank; the HTML page
embeds them; a 300-trial sim renders (its time printed)."""

from __future__ import annotations

import base64
import json
import re
import signal
import subprocess
import sys
import time

import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest
from netutil import records, wait_for
from webutil import CHROMIUM, Console, launch

from papac_net import figures as f
from papac_net.model import ModelParams
from papac_net.nodes.task_node import record_to_json
from papac_net.report import mean_ci, proportion_ci, record_measures, t95
from papac_net.report_html import build_figures, find_inputs, write_report
from papac_net.runs import load_run
from papac_net.sim import run_sim
from papac_net.task import load_task_config

LAYOUT = load_task_config(None).layout
RECORD_FIGURES = {"measures", "paths", "heatmap", "speed", "targets", "times"}


def _papac(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess:
    res = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", *argv], capture_output=True, text=True, timeout=timeout
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return res


def _check_figure(name, fig, path):
    """Every axes labelled; the saved PNG has drawn pixels beyond the background."""
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            assert ax.get_ylabel(), f"{name}: colour bar without a label"
            continue
        assert ax.get_xlabel() and ax.get_ylabel(), f"{name}: axes without labels"
        assert ax.has_data(), f"{name}: empty axes"
    fig.savefig(path, dpi=60)
    plt.close(fig)
    img = matplotlib.image.imread(path)[:, :, :3]
    drawn = np.any(np.abs(img - 1.0) > 0.1, axis=2).mean()
    assert drawn > 0.03, f"{name}: only {drawn:.1%} of the image is drawn"


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """A short ``papac sim --out`` folder and the same session's records as JSON lines."""
    folder = tmp_path_factory.mktemp("sim")
    _papac("sim", "--trials", "30", "--seed", "2", "--out", str(folder / "csv"))
    res = run_sim(ModelParams(), load_task_config(None), trials=30, seed=2)
    (folder / "json").mkdir()
    (folder / "json" / "trials.jsonl").write_text("".join(record_to_json(r) + "\n" for r in res.records))
    return folder


def test_confidence_intervals():
    assert t95(1) == pytest.approx(12.706) and t95(30) == pytest.approx(2.042, abs=2e-3)
    assert t95(100) == pytest.approx(1.984, abs=2e-3)
    m, lo, hi, n = mean_ci([2.0, 3.0, 4.0])
    assert (m, n) == (3.0, 3) and hi - m == pytest.approx(4.303 * 1.0 / 3**0.5, rel=1e-3)
    p, lo, hi, n = proportion_ci(14, 100)  # Wilson: 8.5% .. 22.1%
    assert p == 0.14 and lo == pytest.approx(0.0853, abs=1e-3) and hi == pytest.approx(0.2214, abs=1e-3)
    assert proportion_ci(0, 0)[3] == 0 and np.isnan(proportion_ci(0, 0)[0])


@pytest.mark.parametrize("source", ["csv", "json"])
def test_every_record_figure_is_labelled_and_drawn(sim_run, tmp_path, source):
    inputs = find_inputs(sim_run / source)
    assert len(inputs.records.trials) == 30
    figs = build_figures(inputs, LAYOUT, "papac")
    assert set(figs) == RECORD_FIGURES
    for name, fig in figs.items():
        _check_figure(name, fig, tmp_path / f"{name}.png")
    m = record_measures(inputs.records.trials, "papac")
    assert m["pick_share"][3] == sum(1 for r in inputs.records.trials if r.first_picker is not None)


def test_phases_and_pick_places_follow_the_records(sim_run):
    trials = load_run(sim_run / "json").trials
    passed = next(r for r in trials if r.passes)
    holds = f.holding(passed)
    passer = passed.passes[0][1]
    t_pass = passed.passes[0][0]
    assert f.phase_of(passed, passer, t_pass - 0.01, holds) == "carrying"
    assert f.phase_of(passed, passer, t_pass + 0.01, holds) == "after pick"
    assert f.phase_of(passed, passer, passed.t_start, holds) == "before pick"
    places = f.pick_places(passed, LAYOUT)
    assert places[0] == (LAYOUT.disc_x, passed.disc_y) and places[1] == pytest.approx(passed.passes[0][2:4])
    segs = f.segments(passed, passer)
    assert len(segs) >= 2 and sum(len(s) for s in segs) == len(passed.paths[passer])


def test_the_page_embeds_each_figure_and_the_table(sim_run, tmp_path):
    res = write_report(find_inputs(sim_run / "json"), tmp_path / "rep", LAYOUT)
    page = (tmp_path / "rep" / "report.html").read_text()
    imgs = re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)
    assert len(imgs) == len(res["figures"]) == len(RECORD_FIGURES)
    for b64, name in zip(imgs, res["figures"], strict=True):
        assert base64.b64decode(b64) == (tmp_path / "rep" / name).read_bytes()
    assert "2.91 s (SD 0.83 s)" in page and "(n=30)" in page
    assert "<img" in page and "http" not in page.replace("https://json-schema", "")  # nothing fetched


def test_a_300_trial_sim_report_renders(tmp_path):
    out = tmp_path / "sim300"
    _papac("sim", "--trials", "300", "--seed", "1", "--out", str(out), timeout=600)
    t0 = time.perf_counter()
    res = json.loads(_papac("report", str(out), "--out", str(tmp_path / "rep")).stdout.strip().splitlines()[-1])
    took = time.perf_counter() - t0
    print(f"\n300-trial report: {took:.2f} s wall with interpreter start, {res['seconds']:.2f} s inside")
    assert set(res["figures"]) == {f"{n}.png" for n in RECORD_FIGURES}


def test_a_recorded_session_with_a_bridge_gives_the_decision_and_bridge_figures(procs, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    rec = run / "trials.jsonl"
    procs.start("task", "task", "--trials", "2", "--seed", "3", "--records", str(rec), listen=True)
    procs.start("rec", "record", "--out", str(run / "run.mcap"))
    assert wait_for(lambda: (run / "run.mcap").exists(), 30), procs.log("rec")
    procs.start("tracker", "tracker-bridge", "--source", "sim", "--seed", "8")
    procs.start("agent", "agent", "--seed", "4", "--bridged")
    procs.start("bridge", "motion-bridge", "--driver", "avatar", "--rate", "250", "--no-realtime")
    assert wait_for(lambda: procs.procs["task"].poll() is not None, 180), procs.log("task")[-2000:]
    assert len(records(rec)) == 2
    procs.procs["rec"].send_signal(signal.SIGTERM)
    assert procs.procs["rec"].wait(30) == 0, procs.log("rec")[-2000:]
    inputs = find_inputs(run)
    assert inputs.recording == run / "run.mcap" and len(inputs.records.trials) == 2
    figs = build_figures(inputs, LAYOUT, "papac")
    assert set(figs) == RECORD_FIGURES | {"decision", "bridge"}
    for name in ("decision", "bridge"):
        _check_figure(name, figs[name], tmp_path / f"{name}.png")
    res = json.loads(_papac("report", str(run / "run.mcap"), "--out", str(tmp_path / "rep")).stdout.splitlines()[-1])
    assert {"decision.png", "bridge.png", "paths.png"} <= set(res["figures"])
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "Motion bridge counters" in page and "protective_stops" in page and "watchdog_stops" in page


@pytest.mark.skipif(not CHROMIUM.exists(), reason=f"{CHROMIUM} not installed (apt-get install chromium)")
def test_the_report_opens_in_chromium_with_every_figure_drawn(sim_run, tmp_path):
    """The HTML is self-contained: opened from disk in headless Chromium, with the
    network cut, it loads without console errors and every embedded figure decodes."""
    from playwright.sync_api import sync_playwright

    res = write_report(find_inputs(sim_run / "json"), tmp_path / "rep", LAYOUT)
    with sync_playwright() as pw:
        browser = launch(pw)
        try:
            page = browser.new_page()
            console = Console(page)
            page.route(
                "**/*", lambda route: route.continue_() if route.request.url.startswith("file:") else route.abort()
            )
            page.goto((tmp_path / "rep" / "report.html").resolve().as_uri())
            sizes = page.eval_on_selector_all(
                "img", "imgs => imgs.map(i => [i.complete, i.naturalWidth, i.naturalHeight])"
            )
            text = page.inner_text("body")
        finally:
            browser.close()
    assert console.errors == []
    assert len(sizes) == len(res["figures"]) and all(ok and w > 100 and h > 100 for ok, w, h in sizes), sizes
    assert "2.91 s" in text  # the paper's table is on the page
