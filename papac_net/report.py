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
