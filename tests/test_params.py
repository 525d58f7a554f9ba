"""Parameter files: every refusal names the key and the reason; overrides keep defaults."""

import pytest

from papac_net.config import ConfigError, load_toml
from papac_net.model import ModelParams
from papac_net.task import TaskConfig, load_task_config


def _load(tmp_path, text, cls=ModelParams):
    f = tmp_path / "p.toml"
    f.write_text(text)
    return load_toml(cls, f)


@pytest.mark.parametrize(
    "text, key, reason",
    [
        ("[agent.heading]\nbogus = 1.0\n", "agent.heading.bogus", "unknown key"),
        ("[agent.speed]\nC_v = 'fast'\n", "agent.speed.C_v", "expected a number"),
        ("[agent.speed]\nC_v = true\n", "agent.speed.C_v", "expected a number"),
        ("[agent.speed]\nC_v = nan\n", "agent.speed.C_v", "must be finite"),
        ("[agent.speed]\nC_v = inf\n", "agent.speed.C_v", "must be finite"),
        ("[agent.heading]\nb_g = -3.0\n", "agent.heading.b_g", "must be > 0"),
        ("[human.speed]\nb_v = -1\n", "human.speed.b_v", "must be > 0"),
        ("[agent.decision]\nR_s = 0.0\n", "agent.decision.R_s", "must be > 0"),
        ("[agent.decision]\nR_p = 0\n", "agent.decision.R_p", "must be > 0"),
        ("[agent.passing]\ncentre_A = [0.3]\n", "agent.passing.centre_A", "expected 2 values"),
        ("[agent.heading]\nreset_on_subgoal = 1\n", "agent.heading.reset_on_subgoal", "expected true or false"),
        ("agent = 3\n", "agent", "expected a table"),
        ("dt = 0.5\n", "dt", "within (0, 0.02]"),
        ("dt = 0\n", "dt", "within (0, 0.02]"),
        ("[agent.noise]\ngain_jitter = 2.0\n", "agent.noise.gain_jitter", "within [0, 1]"),
    ],
)
def test_refused_with_key_and_reason(tmp_path, text, key, reason):
    with pytest.raises(ConfigError) as exc:
        _load(tmp_path, text)
    msg = str(exc.value)
    assert key in msg and reason in msg, msg


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        _load(tmp_path, "[agent\n")
    with pytest.raises(ConfigError, match="no such file"):
        load_toml(ModelParams, tmp_path / "missing.toml")


def test_partial_override_keeps_other_defaults_including_the_humans(tmp_path):
    p = _load(tmp_path, "[human.speed]\nC_v = 3.9\n[agent.heading]\nk_g = 50.0\n")
    d = ModelParams()
    assert p.human.speed.C_v == 3.9 and p.agent.heading.k_g == 50.0
    assert p.human.noise == d.human.noise  # human-specific defaults survive
    assert p.human.speed.k_v == d.human.speed.k_v
    assert p.agent.speed == d.agent.speed


def test_layout_refusals(tmp_path):
    with pytest.raises(ConfigError, match="target_colours"):
        _load(tmp_path, "[layout]\ntarget_y = [0.1, 0.2]\n", TaskConfig)
    with pytest.raises(ConfigError, match=r"disc_y_range"):
        _load(tmp_path, "[layout]\ndisc_y_range = [0.5, 2.0]\n", TaskConfig)
    with pytest.raises(ConfigError, match=r"protocol.trials_per_block: expected an integer"):
        _load(tmp_path, "[protocol]\ntrials_per_block = 1.5\n", TaskConfig)


def test_shipped_layout_file_equals_the_defaults():
    assert load_task_config() == TaskConfig()
