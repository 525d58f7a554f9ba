"""The results table: the paper's columns named, each figure marked against its band,
at most 100 columns; the bands are one piece of data that docs/fidelity.md shows."""

from __future__ import annotations

import io
import math
from pathlib import Path

import pytest

from papac_net.report import BANDS, Progress, bands_markdown, results_table

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _summary(**over: object) -> dict[str, object]:
    s: dict[str, object] = {
        "seed": 4,
        "pair": "papac-human",
        "trials_requested": 300,
        "trials_completed": 300,
        "agent_pick_share": 0.49,
        "agent_pass_rate": 0.14,
        "partner_pick_share": 0.51,
        "partner_pass_rate": 0.15,
        "trial_time_mean_s": 2.93,
        "trial_time_sd_s": 0.5,
        "peak_speed_first_half_share": 0.98,
        "initial_heading_error_mean_deg": 91.0,
    }
    s.update(over)
    return s


def _row(table: str, start: str) -> str:
    return next(line for line in table.splitlines() if line.startswith(start))


def test_fits_in_100_columns_and_names_the_papers_columns():
    t = results_table(_summary())
    assert max(len(line) for line in t.splitlines()) <= 100, t
    head = t.splitlines()[0]
    assert "the paper" in head and "this run" in head
    assert "measure" in t and "human-human" in t and "PAPAc-human" in t
    assert "trials completed: 300 of 300" in t


def test_a_faithful_session_is_inside_every_band():
    t = results_table(_summary())
    assert t.count("inside") == len(BANDS) and "OUTSIDE" not in t, t


@pytest.mark.parametrize(
    "key, value, row",
    [
        ("agent_pick_share", 0.30, "share of trials picked up first"),
        ("agent_pick_share", 0.54, "share of trials picked up first"),
        ("agent_pass_rate", 0.086, "passes when it picked up first"),
        ("trial_time_mean_s", 3.4, "trial completion time"),
        ("peak_speed_first_half_share", 0.87, "speed peak in first half"),
        ("initial_heading_error_mean_deg", 5.0, "initial heading error"),
    ],
)
def test_a_figure_outside_its_band_is_marked_on_its_row(key, value, row):
    t = results_table(_summary(**{key: value}))
    assert _row(t, row).endswith("OUTSIDE"), t
    assert t.count("OUTSIDE") == 1 and t.count("inside") == len(BANDS) - 1


def test_band_edges_are_inside():
    t = results_table(_summary(agent_pick_share=0.41, agent_pass_rate=0.18, trial_time_mean_s=3.3))
    assert "OUTSIDE" not in t, t


def test_no_figure_no_mark_and_other_pairs_unjudged():
    t = results_table(_summary(agent_pass_rate=math.nan, trial_time_sd_s=math.nan))
    assert _row(t, "passes when it picked up first").split()[-1] == "10-18%"  # n/a, no mark
    assert "n/a" in _row(t, "passes when it picked up first")
    t = results_table(_summary(pair="human-human", agent_pick_share=0.9))
    assert "inside" not in t and "OUTSIDE" not in t  # the bands are PAPAc-human's


def test_docs_fidelity_shows_the_bands_from_the_code():
    assert bands_markdown() in (DOCS / "fidelity.md").read_text()


def test_progress_lines_every_n_trials_every_30_s_and_at_the_end():
    now = [100.0]
    out = io.StringIO()
    p = Progress("papac demo", 25, out, clock=lambda: now[0])
    for n in range(1, 26):
        now[0] += 1.0
        p.tick(n, 0.5)
    lines = out.getvalue().splitlines()
    assert lines == [
        "papac demo: 10 of 25 trials, 10 s elapsed, PAPAc picked first 50% so far",
        "papac demo: 20 of 25 trials, 20 s elapsed, PAPAc picked first 50% so far",
        "papac demo: 25 of 25 trials, 25 s elapsed, PAPAc picked first 50% so far",
    ]
    out = io.StringIO()
    p = Progress("papac sim", 100, out, clock=lambda: now[0])
    now[0] += 31.0
    p.tick(3)  # slow trials: a line after 30 s even without 10 more trials
    p.tick(3)
    assert out.getvalue().splitlines() == ["papac sim: 3 of 100 trials, 31 s elapsed"]


def test_the_arms_bound_gets_a_line_when_the_run_has_one():
    plain = results_table(_summary())
    assert "the arm's bound" not in plain
    assert "the arm's bound" not in results_table(_summary(trial_time_bound_mean_s=math.nan))
    table = results_table(_summary(trial_time_mean_s=4.06, trial_time_bound_mean_s=3.372))
    line = _row(table, "the arm's bound")
    assert "3.37 s" in line and "this run 4.06 s" in line and len(line) <= 100
