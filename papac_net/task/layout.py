"""The table, the disc, the targets and the protocol, as data (TOML).

The default (``papac_net/data/layout.toml``) is our reading of the paper; see
docs/parameters.md.  Frame: x along the table's length, origin at its centre; y across,
0 at side A's edge and ``width`` at side B's; z up from the table top.  Metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from papac_net.config import ConfigError, load_toml, param
from papac_net.wire.contract import MAX_TARGETS, POS_LIMIT_M

P = "paper (Proof-of-Concept section)"
D = "ours: a reading of the paper's Methods"


@dataclass(frozen=True, slots=True)
class SideLayout:
    """Where an actor standing on one side rests its hand."""

    rest_centre: tuple[float, float] = param(
        (0.3, 0.15), "m", "paper: 0.15 m from the edge, in front of the shoulder", doc="centre of the resting region"
    )
    rest_size: tuple[float, float] = param(
        (0.4, 0.2),
        "m",
        "paper: 0.4 m x 0.2 m, re-drawn every trial",
        "positive",
        doc="extent (x, y) of the resting region",
    )


@dataclass(frozen=True, slots=True)
class Layout:
    """Geometry of the joint pick-and-place table."""

    length: float = param(1.65, "m", P, "positive", "table length (x)")
    width: float = param(0.836, "m", P, "positive", "table width (y)")
    height: float = param(0.995, "m", P, "positive", "table top above the floor")
    disc_x: float = param(-0.6, "m", D, doc="x where discs appear")
    disc_y_range: tuple[float, float] = param(
        (0.2787, 0.5573), "m", "paper: middle third of the width", doc="y range discs appear in (uniform)"
    )
    disc_radius: float = param(0.04, "m", "ours", "positive", "disc radius")
    target_x: float = param(0.6, "m", D, doc="x of the targets (five by default)")
    target_y: tuple[float, ...] = param(
        (0.0836, 0.2508, 0.418, 0.5852, 0.7524), "m", "paper: five evenly spaced", doc="y of each target"
    )
    target_colours: tuple[str, ...] = param(
        ("red", "yellow", "green", "blue", "purple"),
        "",
        "paper: a colour per target (green in the middle)",
        doc="colour of each target's discs",
    )
    target_radius: float = param(
        0.03, "m", "ours", "positive", "disc centre this close to the target completes the trial"
    )
    contact_radius: float = param(
        0.05, "m", "ours: hand touches the disc's rim", "positive", "hand this close to the disc centre picks it up"
    )
    contact_height: float = param(
        0.03,
        "m",
        "ours: above both arms' commands off the table (0.5-0.6 cm and 1.5-1.9 cm p99; docs/fidelity.md)",
        "positive",
        "a hand above this height touches nothing (and releases a held disc)",
    )
    side_A: SideLayout = field(default_factory=SideLayout)
    side_B: SideLayout = field(default_factory=lambda: SideLayout(rest_centre=(0.3, 0.686)))

    def __post_init__(self) -> None:
        # The wire carries any layout within these sanity bounds; the count itself is data.
        if not 1 <= len(self.target_y) <= MAX_TARGETS:
            raise ConfigError(f"target_y: between 1 and {MAX_TARGETS} targets, got {len(self.target_y)}")
        if self.length / 2 > POS_LIMIT_M or self.width > POS_LIMIT_M:
            raise ConfigError(
                f"length, width: the table must fit the wire's position limit (|x|, y <= {POS_LIMIT_M} m), "
                f"got length {self.length}, width {self.width}"
            )
        if len(self.target_y) != len(self.target_colours):
            raise ConfigError(f"target_colours: {len(self.target_colours)} colours for {len(self.target_y)} targets")
        lo, hi = self.disc_y_range
        if not 0 <= lo <= hi <= self.width:
            raise ConfigError(f"disc_y_range: must lie within [0, width={self.width}], got {self.disc_y_range}")
        for i, y in enumerate(self.target_y):
            if not 0 <= y <= self.width:
                raise ConfigError(f"target_y[{i}]: must lie within [0, width={self.width}], got {y}")
        for name in ("disc_x", "target_x"):
            if abs(getattr(self, name)) > self.length / 2:
                raise ConfigError(
                    f"{name}: must lie on the table (|x| <= {self.length / 2}), got {getattr(self, name)}"
                )

    def side(self, name: str) -> SideLayout:
        """The layout of side ``"A"`` or ``"B"``."""
        if name == "A":
            return self.side_A
        if name == "B":
            return self.side_B
        raise ValueError(f"unknown side {name!r}")

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """The table top (x_min, x_max, y_min, y_max), m, table frame."""
        return (-0.5 * self.length, 0.5 * self.length, 0.0, self.width)

    @property
    def n_targets(self) -> int:
        """How many targets this layout has (indices ``0 .. n_targets - 1``)."""
        return len(self.target_y)

    def target(self, index: int) -> tuple[float, float]:
        """Position (m) of target ``index``; IndexError outside ``0 .. n_targets - 1``."""
        if not 0 <= index < len(self.target_y):
            raise IndexError(f"target {index} outside this layout's 0..{len(self.target_y) - 1}")
        return (self.target_x, self.target_y[index])


@dataclass(frozen=True, slots=True)
class Protocol:
    """How many trials, in which blocks, with which pauses."""

    blocks: int = param(2, "1", "paper: 2 experimental blocks", "positive", "number of blocks")
    trials_per_block: int = param(150, "1", "paper: 150 (30 per target)", "positive", "trials in each block")
    practice_trials: int = param(
        0,
        "1",
        "ours: the paper reports none",
        "nonneg",
        "practice trials before the first block (recorded, marked practice, left out of the figures)",
    )
    switch_sides: bool = param(
        True, "", "paper: sides switch after the first block", doc="swap the actors' sides between blocks"
    )
    inter_trial_s: float = param(
        0.3, "s", "ours: the paper gives none", "nonneg", "pause between a completion and the next disc"
    )
    block_pause_s: float = param(1.0, "s", "ours", "nonneg", "pause at the start of each block (actors change sides)")
    max_trial_s: float = param(
        20.0, "s", "ours: a stuck trial is abandoned, recorded incomplete", "positive", "longest a trial may run"
    )


@dataclass(frozen=True, slots=True)
class TaskConfig:
    """The layout file: ``[layout]`` and ``[protocol]`` tables."""

    layout: Layout = field(default_factory=Layout)
    protocol: Protocol = field(default_factory=Protocol)


def default_layout_path() -> Path:
    """The shipped default layout file."""
    return Path(str(resources.files("papac_net") / "data" / "layout.toml"))


def load_task_config(path: str | Path | None = None) -> TaskConfig:
    """Load the layout file (default: the shipped one), refusing bad keys by name."""
    return load_toml(TaskConfig, default_layout_path() if path is None else path)
