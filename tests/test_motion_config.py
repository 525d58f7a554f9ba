"""The motion bridge's TOML: the shipped example is the defaults; bad keys are named."""

from pathlib import Path

import pytest

from bridges.motion.config import MotionConfig
from papac_net.config import ConfigError, load_toml

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"


def test_shipped_motion_toml_is_the_defaults():
    assert load_toml(MotionConfig, DEPLOY / "motion.toml") == MotionConfig()


@pytest.mark.parametrize(
    "text, key",
    [
        ("[limits]\nmax_velocity = [2.0, -1.0, 1.0]\n", "limits"),
        ("[separation]\nintrusion_distance_m = -0.1\n", "separation"),
        ("[bridge]\nrate_hz = 5.0\n", "rate_hz"),
        ("[bridge]\nbogus = 1\n", "bridge.bogus"),
        ("[bridge]\ntransit_lift_m = 0.05\n", "transit_lift_m"),
    ],
)
def test_bad_motion_config_names_the_key(tmp_path, text, key):
    f = tmp_path / "m.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=key):
        load_toml(MotionConfig, f)
