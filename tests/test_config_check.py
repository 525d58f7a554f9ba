"""check_params: a parameter refused in code is refused in a TOML file with the same reason."""

import dataclasses
import math

import pytest

from bridges.motion.bridge import BridgeConfig
from bridges.motion.config import MotionConfig
from bridges.motion.limits import MotionLimits
from bridges.motion.separation import HumanVelocityFilter, SeparationConfig
from papac_net.config import ConfigError, check_params, load_toml, markdown_table, param


@dataclasses.dataclass(frozen=True)
class _Box:
    lo: tuple[float, float] = param((0.0, 0.0), "m", "test", "< hi", axes="xy")
    hi: tuple[float, float] = param((1.0, 1.0), "m", "test", "any", axes="xy")
    dt: float = param(0.01, "s", "test", "(0, 0.02]")
    n: int = param(3, "", "test", ">= 1 & < 10")

    def __post_init__(self) -> None:
        check_params(self)


@pytest.mark.parametrize(
    "section, cls, field, value, reason",
    [
        ("limits", MotionLimits, "max_velocity", [2.0, -1.0, 1.0], "max_velocity[y]: must be > 0, got -1.0"),
        (
            "limits",
            MotionLimits,
            "brake_jerk",
            [600.0, 100.0, 400.0],
            "brake_jerk[y]: must be >= max_jerk[y] = 300.0, got 100.0",
        ),
        ("separation", SeparationConfig, "intrusion_distance_m", -0.1, "intrusion_distance_m: must be >= 0, got -0.1"),
        ("separation", SeparationConfig, "assumed_human_speed_mps", 1.0, "assumed_human_speed_mps: must be >= 1.6"),
        ("separation", SeparationConfig, "stale_after_s", 0.6, "stale_after_s: must be <= max_tracker_age_s = 0.5"),
        ("bridge", BridgeConfig, "rate_hz", 5.0, "rate_hz: must be >= 10, got 5.0"),
        (
            "bridge",
            BridgeConfig,
            "workspace_min",
            [1.0, -0.1, 0.0],
            "workspace_min[x]: must be < workspace_max[x] = 0.9",
        ),
        ("bridge", BridgeConfig, "held_lag_m", True, "held_lag_m: expected a number"),
        ("bridge", BridgeConfig, "require_human", 1, "require_human: expected true or false"),
    ],
)
def test_code_and_file_refuse_with_the_same_reason(tmp_path, section, cls, field, value, reason):
    with pytest.raises(ConfigError) as in_code:
        cls(**{field: tuple(value) if isinstance(value, list) else value})
    f = tmp_path / "m.toml"
    toml = "[" + ", ".join(map(str, value)) + "]" if isinstance(value, list) else str(value).lower()
    f.write_text(f"[{section}]\n{field} = {toml}\n")
    with pytest.raises(ConfigError) as in_file:
        load_toml(MotionConfig, f)
    assert f"{cls.__name__}.{reason}" in str(in_code.value), str(in_code.value)
    assert f"{section}.{reason}" in str(in_file.value), str(in_file.value)
    # Same text after the key's prefix.
    assert str(in_code.value).split(".", 1)[1] == str(in_file.value).split(f"{section}.", 1)[1]


def test_a_cross_field_rule_sees_the_values_from_the_file_and_the_defaults(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text("[separation]\nmax_tracker_age_s = 0.05\n")  # below the default stale_after_s
    with pytest.raises(ConfigError, match=r"separation\.stale_after_s: must be <= max_tracker_age_s = 0\.05"):
        load_toml(MotionConfig, f)
    f.write_text("[separation]\nmax_tracker_age_s = 0.05\nstale_after_s = 0.04\n")
    assert load_toml(MotionConfig, f).separation.stale_after_s == 0.04


def test_the_check_vocabulary():
    b = _Box(lo=[0, 0.5], n=9)  # normalised: floats in a tuple
    assert b.lo == (0.0, 0.5) and isinstance(b.lo[0], float)
    for kw, reason in [
        ({"lo": (0.0, 2.0)}, "_Box.lo[y]: must be < hi[y] = 1.0, got 2.0"),
        ({"dt": 0.0}, "_Box.dt: must be within (0, 0.02], got 0.0"),
        ({"dt": 0.03}, "_Box.dt: must be within (0, 0.02], got 0.03"),
        ({"dt": math.nan}, "_Box.dt: must be finite"),
        ({"n": 10}, "_Box.n: must be < 10, got 10"),
        ({"n": 0}, "_Box.n: must be >= 1, got 0"),
        ({"n": 1.5}, "_Box.n: expected an integer"),
    ]:
        with pytest.raises(ConfigError) as exc:
            _Box(**kw)
        assert reason in str(exc.value), str(exc.value)
    assert _Box(dt=0.02).dt == 0.02
    with pytest.raises(KeyError):
        param(1.0, "m", "test", "strictly positive")
    rows = markdown_table(_Box())
    assert "| < hi |" in rows[0] and "| (0, 0.02] |" in rows[2] and "| >= 1, < 10 |" in rows[3]


def test_the_velocity_filter_arguments_are_checked_the_same_way():
    with pytest.raises(ConfigError, match=r"HumanVelocityFilter\.cutoff_hz: must be > 0"):
        HumanVelocityFilter(cutoff_hz=0.0)
    with pytest.raises(ConfigError, match=r"HumanVelocityFilter\.min_dt_s: must be < max_gap_s = 0\.25"):
        HumanVelocityFilter(min_dt_s=0.25)
