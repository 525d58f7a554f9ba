"""Text renderings of a session's figures beside the paper's (Results section)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence

from papac_net.sim import PAPER


def _pct(x: float) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.0f}%"


def results_table(summary: dict[str, object]) -> str:
    """The paper's results table with this session's figures in the last column."""
    s = summary
    rows = [
        ("share of trials picked up first", "pick_share", _pct(s["agent_pick_share"])),  # type: ignore[arg-type]
        ("passes when it picked up first", "pass_rate", _pct(s["agent_pass_rate"])),  # type: ignore[arg-type]
        ("trial completion time", "trial_time_s", f"{s['trial_time_mean_s']:.2f} s (SD {s['trial_time_sd_s']:.2f})"),
    ]
    head = f"{'measure':34s} {'human-human':>16s} {'PAPAc-human':>16s} {'this run':>18s}"
    lines = [head, "-" * len(head)]
    for name, key, mine in rows:
        hh_m, hh_sd, ph_m, ph_sd = PAPER[key]
        if key == "trial_time_s":
            hh, ph = f"{hh_m:.2f} s (SD {hh_sd:.2f})", f"{ph_m:.2f} s (SD {ph_sd:.2f})"
        else:
            hh, ph = f"{_pct(hh_m)} (SD {_pct(hh_sd)})", f"{_pct(ph_m)} (SD {_pct(ph_sd)})"
        lines.append(f"{name:34s} {hh:>16s} {ph:>16s} {mine:>18s}")
    lines.append(
        f"{'speed peak in first half':34s} {'(most)':>16s} {'(most)':>16s} "
        f"{_pct(s['peak_speed_first_half_share']):>18s}"
    )  # type: ignore[arg-type]
    lines.append(
        f"trials completed: {s['trials_completed']} of {s['trials_requested']}   "
        f"partner picked first: {_pct(s['partner_pick_share'])}   "  # type: ignore[arg-type]
        f"partner passes: {_pct(s['partner_pass_rate'])}   seed {s['seed']}"
    )  # type: ignore[arg-type]
    return "\n".join(lines)


FIDELITY_KEYS = (
    ("trials_completed", "trials completed", "{:.0f}"),
    ("agent_pick_share", "agent pick share", "{:.3f}"),
    ("agent_pass_rate", "agent pass rate", "{:.3f}"),
    ("partner_pick_share", "partner pick share", "{:.3f}"),
    ("partner_pass_rate", "partner pass rate", "{:.3f}"),
    ("trial_time_mean_s", "trial time mean (s)", "{:.3f}"),
    ("trial_time_sd_s", "trial time SD (s)", "{:.3f}"),
    ("peak_speed_first_half_share", "speed peak in first half", "{:.3f}"),
    ("initial_heading_error_mean_deg", "initial heading error (deg)", "{:.1f}"),
    ("path_curvature_mean", "path length / chord", "{:.2f}"),
)


def fidelity_table(summaries: Sequence[dict[str, object]]) -> str:
    """Markdown: mean, SD, min and max of each figure across seeds, plus each seed."""
    lines = ["| figure | mean | SD | min | max | per seed |", "|---|---|---|---|---|---|"]
    for key, name, fmt in FIDELITY_KEYS:
        vals = [float(s[key]) for s in summaries]  # type: ignore[arg-type]
        sd = statistics.stdev(vals) if len(vals) > 1 else 0.0
        per = " ".join(fmt.format(v) for v in vals)
        lines.append(
            f"| {name} | {fmt.format(statistics.fmean(vals))} | {fmt.format(sd)} | "
            f"{fmt.format(min(vals))} | {fmt.format(max(vals))} | {per} |"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# The same measures from trial records, with 95% confidence intervals.

Z95 = 1.959964


def t95(df: int) -> float:
    """Two-sided 95% Student-t critical value for ``df`` degrees of freedom (a table up
    to 9, then the Cornish-Fisher expansion about the normal: within 0.1% of tables)."""
    if df < 1:
        return math.nan
    if df <= 9:
        return (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262)[df - 1]
    z = Z95
    return z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)


def mean_ci(values: Sequence[float]) -> tuple[float, float, float, int]:
    """Mean, 95% CI low and high (Student t), and n; NaNs when there are too few values."""
    n = len(values)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = statistics.fmean(values)
    if n < 2:
        return m, math.nan, math.nan, n
    h = t95(n - 1) * statistics.stdev(values) / math.sqrt(n)
    return m, m - h, m + h, n


def proportion_ci(k: int, n: int) -> tuple[float, float, float, int]:
    """Share k/n with its 95% Wilson interval, and n (NaNs for n = 0)."""
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    p, z2 = k / n, Z95**2
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return p, max(0.0, centre - half), min(1.0, centre + half), n


#: (name, PAPER key, unit) of the measures :func:`record_measures` returns, in table order.
MEASURES = (
    ("share of trials picked up first", "pick_share", "share"),
    ("passes when it picked up first", "pass_rate", "share"),
    ("trial completion time", "trial_time_s", "s"),
)


def record_measures(records: Sequence, agent: str) -> dict[str, tuple[float, float, float, int]]:
    """The paper's three measures of ``agent`` from trial records (:class:`TrialRecord`),
    each as (value, 95% CI low, high, n): PAPER key -> figures."""
    picked = [r for r in records if r.first_picker is not None]
    mine = [r for r in picked if r.first_picker == agent]
    passed = sum(1 for r in mine if any(p[1] == agent for p in r.passes))
    times = [r.duration for r in records if r.completed and r.duration is not None]
    return {
        "pick_share": proportion_ci(len(mine), len(picked)),
        "pass_rate": proportion_ci(passed, len(mine)),
        "trial_time_s": mean_ci(times),
    }


def _fmt(value: float, unit: str) -> str:
    if value is None or math.isnan(value):
        return "n/a"
    return f"{100 * value:.0f}%" if unit == "share" else f"{value:.2f} s"


def measures_rows(measures: dict[str, tuple[float, float, float, int]]) -> list[tuple[str, str, str, str]]:
    """Rows (measure, human-human, PAPAc-human, this run with CI and n) of the results
    table; the paper's columns are mean (SD)."""
    rows = []
    for name, key, unit in MEASURES:
        hh_m, hh_sd, ph_m, ph_sd = PAPER[key]
        v, lo, hi, n = measures[key]
        mine = f"{_fmt(v, unit)} [{_fmt(lo, unit)}, {_fmt(hi, unit)}] (n={n})"
        rows.append(
            (name, f"{_fmt(hh_m, unit)} (SD {_fmt(hh_sd, unit)})", f"{_fmt(ph_m, unit)} (SD {_fmt(ph_sd, unit)})", mine)
        )
    return rows
