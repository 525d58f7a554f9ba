"""The report's figures (matplotlib, Agg): pure functions from run data to Figures.

Every function returns a :class:`matplotlib.figure.Figure` with its axes labelled;
:mod:`papac_net.report_html` saves them.  Positions in m (table frame), times in s,
speeds in m/s.  The data are trial records (:class:`papac_net.task.record.TrialRecord`)
and, from a recording, the decoded ``agent/<id>/state`` and ``bridge/<id>/state``
streams (:class:`Series`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import matplotlib

matplotlib.use("Agg")  # no display: files only

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import is_color_like  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from papac_net.report import MEASURES, PAPER  # noqa: E402
from papac_net.task.layout import Layout  # noqa: E402
from papac_net.task.record import TrialRecord  # noqa: E402

PHASES = ("before pick", "carrying", "after pick")
PHASE_COLOURS = {"before pick": "tab:blue", "carrying": "tab:red", "after pick": "tab:green"}
#: Segments shorter than this are corrections, not movements (as in papac_net.sim).
MIN_CHORD_M = 0.05
MIN_DURATION_S = 0.1
PROFILE_POINTS = 50


@dataclass
class Series:
    """One stream from a recording: times (s from the recording's start) and values."""

    t: list[float] = field(default_factory=list)
    values: dict[str, list] = field(default_factory=dict)

    def add(self, t: float, **values: object) -> None:
        self.t.append(t)
        for k, v in values.items():
            self.values.setdefault(k, []).append(v)


# ---------------------------------------------------------------------------
# Pure helpers.


def holding(r: TrialRecord) -> dict[str, list[tuple[float, float]]]:
    """When each actor held the disc in trial ``r``: actor -> [(from, to)] s.

    A pick starts a hold; the holder's next pass ends it, or the trial's end.  A trial
    whose pass times are unknown (read from CSV) gives {}."""
    if any(math.isnan(p[0]) for p in r.passes):
        return {}
    end = r.t_end if r.t_end is not None else math.inf
    out: dict[str, list[tuple[float, float]]] = {}
    passes = sorted(r.passes)
    for t, actor in sorted(r.picks):
        stop = next((p[0] for p in passes if p[1] == actor and p[0] >= t), end)
        out.setdefault(actor, []).append((t, stop))
    return out


def phase_of(r: TrialRecord, actor: str, t: float, holds: dict[str, list[tuple[float, float]]]) -> str:
    """:data:`PHASES` of ``actor`` at ``t``: before the trial's first pick, carrying the
    disc, or after the first pick without it."""
    if r.t_first_pick is None or t < r.t_first_pick:
        return "before pick"
    if any(a <= t < b for a, b in holds.get(actor, ())):
        return "carrying"
    return "after pick"


def pick_places(r: TrialRecord, layout: Layout) -> list[tuple[float, float]]:
    """Where each pick happened: the first at the disc's spawn place, each later one at
    the pass before it (unknown pass places are left out)."""
    out = []
    passes = sorted(r.passes)
    for i, _ in enumerate(sorted(r.picks)):
        if i == 0:
            out.append((layout.disc_x, r.disc_y))
        elif i - 1 < len(passes) and not math.isnan(passes[i - 1][2]):
            out.append((passes[i - 1][2], passes[i - 1][3]))
    return out


def segments(r: TrialRecord, actor: str) -> list[np.ndarray]:
    """``actor``'s path in trial ``r`` cut into sub-movements at its picks and passes
    and the first pick: arrays of rows (t, x, y, z)."""
    path = np.asarray(r.paths.get(actor, ()), dtype=float)
    if len(path) < 3:
        return []
    cuts = {t for t, a in r.picks if a == actor} | {p[0] for p in r.passes if p[1] == actor and not math.isnan(p[0])}
    if r.t_first_pick is not None:
        cuts.add(r.t_first_pick)
    idx = sorted({int(np.searchsorted(path[:, 0], t)) for t in cuts} | {0, len(path)})
    return [path[a:b] for a, b in zip(idx, idx[1:], strict=False) if b - a >= 3]


def speed_profile(seg: np.ndarray) -> tuple[np.ndarray, float] | None:
    """A sub-movement's speed resampled on normalised time 0..1 (:data:`PROFILE_POINTS`
    points), divided by its peak, and the peak's normalised time; None for a correction."""
    t, xy = seg[:, 0], seg[:, 1:3]
    dur = t[-1] - t[0]
    if dur < MIN_DURATION_S or np.hypot(*(xy[-1] - xy[0])) < MIN_CHORD_M:
        return None
    v = np.hypot(*np.diff(xy, axis=0).T) / np.maximum(np.diff(t), 1e-9)
    tm = (t[:-1] + t[1:]) / 2
    peak = float(v.max())
    if peak <= 0:
        return None
    u = (tm - t[0]) / dur
    grid = np.linspace(0, 1, PROFILE_POINTS)
    return np.interp(grid, u, v / peak), float(u[int(v.argmax())])


# ---------------------------------------------------------------------------
# Figures.


def _table(ax, layout: Layout) -> None:
    ax.add_patch(Rectangle((-layout.length / 2, 0), layout.length, layout.width, fill=False, lw=1, ec="0.3"))
    for y, colour in zip(layout.target_y, layout.target_colours, strict=True):
        # A layout may name a colour matplotlib does not know: draw that target grey, not fail.
        face = colour if is_color_like(colour) else "0.5"
        ax.add_patch(plt.Circle((layout.target_x, y), layout.target_radius, color=face, alpha=0.6))
    ax.set_xlim(-layout.length / 2 - 0.05, layout.length / 2 + 0.05)
    ax.set_ylim(-0.05, layout.width + 0.05)
    ax.set_aspect("equal")
    ax.set_xlabel("x along the table (m)")
    ax.set_ylabel("y across the table (m)")


def fig_measures(measures: dict[str, tuple[float, float, float, int]]) -> Figure:
    """The paper's three measures: human-human and PAPAc-human (mean ± SD) beside this
    run (value with its 95% CI)."""
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), layout="constrained")
    for ax, (name, key, unit) in zip(axes, MEASURES, strict=True):
        hh_m, hh_sd, ph_m, ph_sd = PAPER[key]
        v, lo, hi, n = measures[key]
        scale = 100 if unit == "share" else 1
        ax.bar([0, 1], [hh_m * scale, ph_m * scale], yerr=[hh_sd * scale, ph_sd * scale], color="0.7", capsize=4)
        if not math.isnan(v):
            err = [[(v - lo) * scale], [(hi - v) * scale]] if not math.isnan(lo) else None
            ax.bar([2], [v * scale], yerr=err, color="tab:orange", capsize=4)
        ax.set_xticks([0, 1, 2], ["human-\nhuman", "PAPAc-\nhuman", f"this run\n(n={n})"])
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("pair (paper: mean ± SD; this run: 95% CI)")
        ax.set_ylabel("%" if unit == "share" else "s")
    return fig


def fig_paths(records: Sequence[TrialRecord], layout: Layout, max_trials: int = 12) -> Figure:
    """Both actors' hand paths over the table for a sample of trials, coloured by phase."""
    actors = sorted({a for r in records for a in r.paths})
    fig, axes = plt.subplots(1, max(1, len(actors)), figsize=(6 * max(1, len(actors)), 3.8), layout="constrained")
    axes = np.atleast_1d(axes)
    step = max(1, len(records) // max_trials)
    sample = list(records)[::step][:max_trials]
    for ax, actor in zip(axes, actors, strict=False):
        _table(ax, layout)
        for r in sample:
            path = np.asarray(r.paths.get(actor, ()), dtype=float)
            if len(path) < 2:
                continue
            holds = holding(r)
            phases = [phase_of(r, actor, t, holds) for t in path[:, 0]]
            start = 0
            for i in range(1, len(path) + 1):
                if i == len(path) or phases[i] != phases[start]:
                    seg = path[start : min(i + 1, len(path))]
                    ax.plot(seg[:, 1], seg[:, 2], color=PHASE_COLOURS[phases[start]], lw=0.8, alpha=0.8)
                    start = i
        ax.set_title(f"{actor}: {len(sample)} of {len(records)} trials", fontsize=10)
    for ph in PHASES:
        axes[0].plot([], [], color=PHASE_COLOURS[ph], label=ph)
    axes[0].legend(loc="lower left", fontsize=8)
    return fig


def fig_heatmap(records: Sequence[TrialRecord], layout: Layout, bins: float = 0.025) -> Figure:
    """Where the hands went (both actors, every trial: the paper's Fig. 3) with the
    places of picks and passes on top."""
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    pts = [np.asarray(p, dtype=float)[:, 1:3] for r in records for p in r.paths.values() if len(p)]
    xy = np.concatenate(pts) if pts else np.zeros((0, 2))
    xe = np.arange(-layout.length / 2, layout.length / 2 + bins, bins)
    ye = np.arange(0, layout.width + bins, bins)
    h, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=(xe, ye)) if len(xy) else (np.zeros((len(xe) - 1, len(ye) - 1)),)
    im = ax.imshow(np.log1p(h.T), origin="lower", extent=(xe[0], xe[-1], ye[0], ye[-1]), cmap="viridis", aspect="equal")
    fig.colorbar(im, ax=ax, label="log(1 + hand samples per cell)")
    picks = np.array([p for r in records for p in pick_places(r, layout)]).reshape(-1, 2)
    passes = np.array([(p[2], p[3]) for r in records for p in r.passes if not math.isnan(p[2])]).reshape(-1, 2)
    ax.scatter(picks[:, 0], picks[:, 1], s=10, c="white", edgecolors="k", lw=0.4, label=f"picks ({len(picks)})")
    ax.scatter(passes[:, 0], passes[:, 1], s=18, c="red", marker="x", lw=1, label=f"passes ({len(passes)})")
    _table(ax, layout)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title("where the hands went, picks and passes", fontsize=10)
    return fig


def fig_speed(records: Sequence[TrialRecord], max_lines: int = 60) -> Figure:
    """Speed profiles of sub-movements on normalised time, each divided by its peak,
    and where in the movement the peak fell."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 3.6), layout="constrained")
    actors = sorted({a for r in records for a in r.paths})
    grid = np.linspace(0, 1, PROFILE_POINTS)
    for i, actor in enumerate(actors):
        profs = [p for r in records for s in segments(r, actor) if (p := speed_profile(s)) is not None]
        if not profs:
            continue
        colour = f"C{i}"
        for prof, _ in profs[:: max(1, len(profs) // max_lines)]:
            ax.plot(grid, prof, color=colour, lw=0.4, alpha=0.25)
        ax.plot(grid, np.median([p for p, _ in profs], axis=0), color=colour, lw=2, label=f"{actor} median")
        peaks = [u for _, u in profs]
        first = sum(1 for u in peaks if u <= 0.5) / len(peaks)
        ax2.hist(peaks, bins=20, range=(0, 1), alpha=0.5, color=colour, label=f"{actor}: {100 * first:.0f}% first half")
    ax.set_xlabel("time within the sub-movement (0 start, 1 end)")
    ax.set_ylabel("speed / peak speed")
    ax.legend(fontsize=8)
    ax2.axvline(0.5, color="k", lw=0.8, ls="--")
    ax2.set_xlabel("position of the speed peak (normalised time)")
    ax2.set_ylabel("sub-movements")
    ax2.legend(fontsize=8)
    return fig


def check_targets(records: Sequence[TrialRecord], layout: Layout) -> None:
    """Raise ValueError, naming the first trial, if a record's target is not one of ``layout``'s:
    the records were made with another layout (the run folder keeps its own layout.toml)."""
    for r in records:
        if not 0 <= r.target < layout.n_targets:
            raise ValueError(
                f"trial {r.trial} has target {r.target}, but the layout has {layout.n_targets} targets "
                f"(0..{layout.n_targets - 1}): use the layout the run was made with (its layout.toml)"
            )


def fig_targets(records: Sequence[TrialRecord], layout: Layout, agent: str) -> Figure:
    """Pass rate per target (one bar group per target of ``layout``): of the trials an actor
    picked up first, the share it passed.  ValueError if a record's target is not in ``layout``."""
    check_targets(records, layout)
    fig, ax = plt.subplots(figsize=(6, 3.4), layout="constrained")
    actors = sorted({r.first_picker for r in records if r.first_picker is not None})
    n_t = layout.n_targets
    width = 0.8 / max(1, len(actors))
    for i, actor in enumerate(actors):
        rates, ns = [], []
        for t in range(n_t):
            mine = [r for r in records if r.target == t and r.first_picker == actor]
            ns.append(len(mine))
            rates.append(100 * sum(1 for r in mine if any(p[1] == actor for p in r.passes)) / len(mine) if mine else 0)
        x = np.arange(n_t) + (i - (len(actors) - 1) / 2) * width
        ax.bar(x, rates, width, label=actor + (" (agent)" if actor == agent else ""), color=f"C{i}")
        for xi, n in zip(x, ns, strict=True):
            ax.text(xi, 1, f"n={n}", ha="center", fontsize=6, rotation=90, va="bottom")
    ax.set_xticks(range(n_t), [f"{t}\n{c}" for t, c in enumerate(layout.target_colours)])
    ax.set_xlabel("target (0 nearest side A)")
    ax.set_ylabel("passes when picked up first (%)")
    ax.legend(fontsize=8)
    return fig


def fig_times(records: Sequence[TrialRecord]) -> Figure:
    """Trial completion time of each trial over the session, with a running median."""
    fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
    done = [(r.trial, r.duration) for r in records if r.completed and r.duration is not None]
    if done:
        x, y = np.array(done).T
        ax.plot(x, y, ".", ms=3, color="0.4", label="trial")
        k = max(1, min(25, len(y) // 5))
        med = [float(np.median(y[max(0, i - k) : i + k + 1])) for i in range(len(y))]
        ax.plot(x, med, color="tab:orange", lw=2, label=f"running median (±{k} trials)")
    ab = [r.trial for r in records if not r.completed]
    if ab:
        ax.plot(ab, [0] * len(ab), "rx", label="abandoned")
    ax.set_xlabel("trial")
    ax.set_ylabel("completion time (s)")
    ax.legend(fontsize=8)
    return fig


def fig_decision(state: Series, trial_starts: Sequence[float]) -> Figure:
    """The pass decision variable x_p (eq 8; > 0: pass) over the session, trial starts marked."""
    fig, ax = plt.subplots(figsize=(9, 3.2), layout="constrained")
    ax.plot(state.t, state.values.get("x_p", []), lw=0.8, label="x_p")
    for t in trial_starts:
        ax.axvline(t, color="0.8", lw=0.5, zorder=0)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("time since the recording started (s)")
    ax.set_ylabel("x_p (> 0: pass)")
    ax.legend(fontsize=8)
    return fig


def fig_bridge(bridge: Series) -> Figure:
    """The motion bridge: separation and the protective separation distance S_p over
    time, protective and watchdog stops shaded."""
    fig, ax = plt.subplots(figsize=(9, 3.4), layout="constrained")
    t = np.asarray(bridge.t)
    ax.plot(t, bridge.values.get("separation_m", []), lw=0.8, label="separation")
    ax.plot(t, bridge.values.get("s_p_m", []), lw=0.8, label="S_p")
    modes = bridge.values.get("mode", [])
    for mode, colour in (("protective_stop", "tab:red"), ("watchdog_stop", "tab:purple"), ("slowed", "gold")):
        on = np.array([m == mode for m in modes])
        if on.any():
            ax.fill_between(t, 0, 1, where=on, transform=ax.get_xaxis_transform(), color=colour, alpha=0.25, label=mode)
    # S_p is huge while the human is unknown (a stale tracker stops the arm): keep the
    # axis on the distances that happen and say what is off it.
    sep, sp = np.asarray(bridge.values.get("separation_m", [])), np.asarray(bridge.values.get("s_p_m", []))
    if len(sep):
        top = 1.25 * max(float(np.percentile(sep, 99)), float(np.percentile(sp, 90)) if len(sp) else 0.0, 0.1)
        ax.set_ylim(0, top)
        off = float(np.mean(sp > top)) if len(sp) else 0.0
        if off > 0:
            ax.set_title(f"S_p above the axis {100 * off:.1f}% of the time (human unknown or fast)", fontsize=9)
    ax.set_xlabel("time since the recording started (s)")
    ax.set_ylabel("distance (m)")
    ax.legend(fontsize=8, loc="upper right")
    return fig
