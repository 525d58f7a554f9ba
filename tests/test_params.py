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
        ("[agent.heading]\nb_g = -3.0\n", "agent.heading.b_g", "within (0, 1000], got -3.0"),
        ("[human.speed]\nb_v = -1\n", "human.speed.b_v", "within (0, 1000], got -1"),
        ("[agent.decision]\nR_s = 0.0\n", "agent.decision.R_s", "within (0, 3], got 0.0"),
        ("[agent.decision]\nR_p = 0\n", "agent.decision.R_p", "within (0, 3], got 0"),
        # Plausibility: absurd values (a typo, a wrong unit) are refused with the range and the value.
        ("[agent.speed]\nC_v = 1e9\n", "agent.speed.C_v", "must be <= 10, got 1000000000.0"),
        ("[agent.speed]\nC_v = 0\n", "agent.speed.C_v", "must be > 0, got 0"),
        ("[human.speed]\nk_v = 4e7\n", "human.speed.k_v", "within (0, 1e5], got 40000000.0"),
        ("[agent.heading]\nb_g = 5000\n", "agent.heading.b_g", "within (0, 1000], got 5000"),
        ("[agent.heading]\nk_g = 1e6\n", "agent.heading.k_g", "within (0, 1e5]"),
        ("[agent.heading]\nc2 = 0\n", "agent.heading.c2", "within (0, 10]"),
        ("[agent.decision]\nR_max = 12\n", "agent.decision.R_max", "within (0, 3], got 12"),
        ("[human.decision]\nR_sc = 700\n", "human.decision.R_sc", "within (0, 3], got 700"),
        ("[agent.decision]\ntau_x = 0.001\n", "agent.decision.tau_x", "within [0.02, 10], got 0.001"),
        ("[agent.decision]\ndelta_p = 1000\n", "agent.decision.delta_p", "within (0, 100]"),
        ("[agent.decision]\nsigma_p = -50\n", "agent.decision.sigma_p", "within [-10, 10]"),
        ("[human.noise]\ndelay_s = 150\n", "human.noise.delay_s", "within [0, 2], got 150"),
        ("[agent.passing]\ncentre_A = [0.33, 53]\n", "agent.passing.centre_A[1]", "within [-3, 3], got 53"),
        ("[agent.passing]\nlift_tau = 0.0001\n", "agent.passing.lift_tau", "within [0.001, 10]"),
        ("[agent.passing]\nlift_height = 6\n", "agent.passing.lift_height", "within (0, 0.5]"),
        ("[agent.keep_out]\nmargin = 8\n", "agent.keep_out.margin", "within [0, 1], got 8"),
        ("[human]\nmake_room = 20\n", "human.make_room", "within [0, 1], got 20"),
        ("arrive_distance = 1\n", "arrive_distance", "unknown key"),
        ("[agent]\narrive_distance = 1\n", "agent.arrive_distance", "within (0, 0.2], got 1"),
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


def test_every_physical_number_has_a_range():
    """No model number is left unbounded above: each carries a range that refuses absurd
    values (bools and the named fraction ``unit`` aside)."""
    import dataclasses

    from papac_net.config import _rules

    def leaves(obj, prefix=""):
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                yield from leaves(v, f"{prefix}{f.name}.")
            elif not isinstance(v, bool):
                yield f"{prefix}{f.name}", f.metadata["check"]

    unbounded = []
    for key, check in leaves(ModelParams()):
        ops = [op for rule in _rules(check) for op, _ in rule.tests]
        if not any(op in ("<", "<=") for op in ops) or not any(op in (">", ">=") for op in ops):
            unbounded.append((key, check))
    assert unbounded == []


def test_defaults_and_documented_alternatives_load(tmp_path):
    # Fajen & Warren's locomotion values (docs/model.md) and the human's defaults as PAPAc's.
    fw = "[agent.heading]\nb_g = 3.25\nk_g = 7.5\nk_o = 198\nc3 = 6.5\nc4 = 0.8\n"
    assert _load(tmp_path, fw).agent.heading.k_o == 198.0
    assert _load(tmp_path, "[agent.speed]\nC_v = 3.2\n[agent.noise]\ndelay_s = 0.15\n").agent.speed.C_v == 3.2
    assert _load(tmp_path, "dt = 0.02\n").dt == 0.02
