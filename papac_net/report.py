"""Text renderings of a session's figures beside the paper's (Results section)."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TextIO

from papac_net.sim import PAPER


def _pct(x: float) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.0f}%"


@dataclass(frozen=True)
class Band:
    """The range a session's figure must fall in for us to call PAPAc-human faithful to
    the paper (docs/fidelity.md, for one session of the 2 x 150-trial protocol)."""

    key: str  #: the :func:`papac_net.sim.summarise` figure
    measure: str  #: as docs/fidelity.md names it
    lo: float | None  #: inclusive; None: unbounded (shares as fractions, times in s, angles in deg)
    hi: float | None
    unit: str  #: "share", "s" or "deg"

    def holds(self, value: float) -> bool | None:
        """Whether ``value`` is inside the band (None when it is NaN: no figure)."""
        if value is None or math.isnan(value):
            return None
        return (self.lo is None or value >= self.lo) and (self.hi is None or value <= self.hi)

    def shown(self) -> str:
        """The band as docs/fidelity.md writes it: ``41-53%``, ``2.6-3.3 s``, ``>= 90%``."""

        def num(x: float) -> str:
            return f"{100 * x:.0f}" if self.unit == "share" else f"{x:g}"

        suffix = {"share": "%", "s": " s", "deg": " deg"}[self.unit]
        if self.lo is not None and self.hi is not None:
            return f"{num(self.lo)}-{num(self.hi)}{suffix}"
        if self.lo is not None:
            return f">= {num(self.lo)}{suffix}"
        return f"<= {num(self.hi)}{suffix}"  # type: ignore[arg-type]


#: The bands we hold a PAPAc-human session to: the one source of docs/fidelity.md's table
#: (``bands_markdown``) and of the results table's inside/outside marks.
BANDS: tuple[Band, ...] = (
    Band("agent_pick_share", "share of trials PAPAc picked up first", 0.41, 0.53, "share"),
    Band("agent_pass_rate", "passes when it picked up first", 0.10, 0.18, "share"),
    Band("trial_time_mean_s", "trial completion time", 2.6, 3.3, "s"),
    Band("peak_speed_first_half_share", "speed peak in the first half of a sub-movement", 0.90, None, "share"),
    Band("initial_heading_error_mean_deg", "mean initial heading error to a new sub-goal", 10.0, None, "deg"),
)

#: What the paper reports for the measures it gives no number for.
_PAPER_WORDS = {
    "peak_speed_first_half_share": "most",
    "initial_heading_error_mean_deg": "curved paths",
}

_PAPER_N = {"human-human": 10, "PAPAc-human": 6}  # pairs, Lamb et al. 2017


def bands_markdown() -> str:
    """docs/fidelity.md's table of the paper's figures and our bands (generated from
    :data:`BANDS` and :data:`papac_net.sim.PAPER`)."""
    lines = [
        f"| measure | human-human (n={_PAPER_N['human-human']} pairs) | PAPAc-human (n={_PAPER_N['PAPAc-human']}) "
        "| band we hold PAPAc-human to |",
        "|---|---|---|---|",
    ]
    for b in BANDS:
        hh, ph = _paper_cells(b, md=True)
        lines.append(f"| {b.measure} | {hh} | {ph} | {b.shown()} |")
    return "\n".join(lines)


_PAPER_KEY = {"agent_pick_share": "pick_share", "agent_pass_rate": "pass_rate", "trial_time_mean_s": "trial_time_s"}


def _paper_cells(b: Band, md: bool = False) -> tuple[str, str]:
    """The paper's human-human and PAPAc-human cells for band ``b``: mean (SD), or words."""
    if b.key not in _PAPER_KEY:
        word = _PAPER_WORDS[b.key]
        return word, word
    hh_m, hh_sd, ph_m, ph_sd = PAPER[_PAPER_KEY[b.key]]
    if b.unit == "s":
        return f"{hh_m:.2f} s (SD {hh_sd:.2f})", f"{ph_m:.2f} s (SD {ph_sd:.2f})"
    if md:  # docs/fidelity.md writes the SD in points, without its own % sign
        return f"{_pct(hh_m)} (SD {100 * hh_sd:.0f})", f"{_pct(ph_m)} (SD {100 * ph_sd:.0f})"
    return f"{_pct(hh_m)} (SD {_pct(hh_sd)})", f"{_pct(ph_m)} (SD {_pct(ph_sd)})"


#: Short names of the results table's rows (the table fits in 100 columns).
_ROW_NAMES = {
    "agent_pick_share": "share of trials picked up first",
    "agent_pass_rate": "passes when it picked up first",
    "trial_time_mean_s": "trial completion time",
    "peak_speed_first_half_share": "speed peak in first half",
    "initial_heading_error_mean_deg": "initial heading error",
}

#: Column widths of the results table: measure, the paper's two, this run, band, mark.
_WIDTHS = (31, 16, 16, 16, 9, 7)


def _this_run(b: Band, s: dict[str, object]) -> str:
    v = s[b.key]
    if b.unit == "s":
        sd = s.get("trial_time_sd_s", math.nan)
        if v is None or math.isnan(v):  # type: ignore[arg-type]
            return "n/a"
        return f"{v:.2f} s (SD {sd:.2f})" if not math.isnan(sd) else f"{v:.2f} s"  # type: ignore[arg-type]
    if b.unit == "deg":
        return "n/a" if v is None or math.isnan(v) else f"{v:.0f} deg"  # type: ignore[arg-type]
    return _pct(v)  # type: ignore[arg-type]


def results_table(summary: dict[str, object]) -> str:
    """The paper's results table beside this session's figures, each marked inside or
    OUTSIDE its band (:data:`BANDS`, docs/fidelity.md); at most 100 columns wide.

    The two "paper" columns are Lamb et al.'s (mean and SD over pairs); "this run" and
    the mark are this session's.  The bands are PAPAc-human's: a session whose agent seat
    is not PAPAc (``--agent human``) gets no marks.
    """
    s = summary
    papac_seat = str(s.get("pair", "papac")).startswith("papac")
    w = _WIDTHS

    def row(cells: tuple[str, ...]) -> str:
        first, *rest = cells
        return (f"{first:{w[0]}s} " + " ".join(f"{c:>{n}s}" for c, n in zip(rest, w[1:]))).rstrip()

    paper, mine = "-- the paper (Lamb et al. 2017) --", "-- this run --"
    span = f"{'':{w[0]}s} {paper:^{w[1] + 1 + w[2]}s} {mine:^{w[3] + w[4] + w[5] + 2}s}"
    lines = [span.rstrip(), row(("measure", "human-human", "PAPAc-human", "this run", "band", ""))]
    lines.append("-" * (sum(w) + len(w) - 1))
    for b in BANDS:
        hh, ph = _paper_cells(b)
        held = b.holds(s[b.key]) if papac_seat else None  # type: ignore[arg-type]
        mark = "" if held is None else ("inside" if held else "OUTSIDE")
        lines.append(row((_ROW_NAMES[b.key], hh, ph, _this_run(b, s), b.shown() if papac_seat else "-", mark)))
    lines.append(
        f"trials completed: {s['trials_completed']} of {s['trials_requested']}   "
        f"partner picked first: {_pct(s['partner_pick_share'])}   "  # type: ignore[arg-type]
        f"partner passes: {_pct(s['partner_pass_rate'])}   seed {s['seed']}"
    )  # type: ignore[arg-type]
    bound = s.get("trial_time_bound_mean_s")
    if isinstance(bound, float) and math.isfinite(bound):
        lines.append(
            f"the arm's bound: trial time {bound:.2f} s at its joint limits on PAPAc's paths "
            f"(this run {s['trial_time_mean_s']:.2f} s)"
        )
    lines.append("paper: mean (SD) over pairs; band: a PAPAc-human session of 2 x 150 trials (docs/fidelity.md)")
    return "\n".join(lines)


class Progress:
    """Progress lines on a stream that is not a terminal (a log, a pipe, CI), where a
    bar would be noise: one line every ``every`` trials or ``every_s`` seconds, whichever
    comes first, and one when the last trial ends.

    A line reads ``LABEL: 10 of 30 trials, 42 s elapsed, PAPAc picked first 50% so far``.
    """

    def __init__(
        self,
        label: str,
        total: int,
        stream: TextIO,
        every: int = 10,
        every_s: float = 30.0,
        clock: Callable[[], float] = time.monotonic,
        unit: str = "trials",
    ) -> None:
        self.label, self.total, self.stream, self.every, self.every_s = label, total, stream, every, every_s
        self.clock, self.unit = clock, unit
        self.t0 = clock()
        self._last_n = 0
        self._last_t = self.t0
        self.lines = 0  #: lines printed so far

    def tick(self, done: int, pick_share: float = math.nan) -> None:
        """``done`` of the total have ended; ``pick_share`` (a fraction, NaN: unknown) is
        this run's share of trials PAPAc picked up first so far."""
        now = self.clock()
        due = done - self._last_n >= self.every or now - self._last_t >= self.every_s
        if done >= self.total and self._last_n < self.total:
            due = True
        if not due:
            return
        self._last_n, self._last_t = done, now
        share = "" if math.isnan(pick_share) else f", PAPAc picked first {_pct(pick_share)} so far"
        print(
            f"{self.label}: {done} of {self.total} {self.unit}, {now - self.t0:.0f} s elapsed{share}",
            file=self.stream,
            flush=True,
        )
        self.lines += 1

    def update(self, records: Sequence, agent: str) -> None:
        """:meth:`tick` from trial records (:class:`TrialRecord`; practice trials left out)."""
        recs = [r for r in records if not r.practice]
        picked = [r for r in recs if r.first_picker is not None]
        share = sum(1 for r in picked if r.first_picker == agent) / len(picked) if picked else math.nan
        self.tick(len(recs), share)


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
