"""The motion bridge's configuration file: ``[limits]``, ``[separation]``, ``[bridge]``.

Loaded with :func:`papac_net.config.load_toml`, so a bad key is refused by name with the
reason; every field's unit, default and source is in docs/parameters.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bridges.motion.bridge import BridgeConfig
from bridges.motion.limits import MotionLimits
from bridges.motion.separation import SeparationConfig


@dataclass(frozen=True, slots=True)
class MotionConfig:
    """Everything the bridge is configured with."""

    limits: MotionLimits = field(default_factory=MotionLimits)
    separation: SeparationConfig = field(default_factory=SeparationConfig)
    bridge: BridgeConfig = field(default_factory=BridgeConfig)


def documented() -> tuple[str, MotionConfig]:
    """The ``papac.parameters`` plug-in: the heading and defaults for docs/parameters.md."""
    return (
        "Motion bridge (`papac motion-bridge --config FILE`, example: deploy/motion.toml)\n"
        "The monitor's `separation.loop_period_s` must equal `1 / bridge.rate_hz` (the bridge sets both"
        " from `--rate`). docs/safety.md explains each term.\n",
        MotionConfig(),
    )
