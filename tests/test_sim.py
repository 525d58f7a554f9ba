"""The closed loop in one process: completion, liveness over seeds, determinism, the CLI."""

import json

from papac_net import cli
from papac_net.model import ModelParams
from papac_net.sim import run_sim, summarise
from papac_net.task import load_task_config

CFG = load_task_config()
P = ModelParams()

REQUIRED = (
    "trials_requested",
    "trials_completed",
    "agent_pick_share",
    "agent_pass_rate",
    "partner_pick_share",
    "partner_pass_rate",
    "trial_time_mean_s",
    "trial_time_sd_s",
    "peak_speed_first_half_share",
    "seed",
)


def test_no_deadlock_over_many_seeds_with_either_partner():
    for partner in ("human", "papac"):
        for seed in range(12):
            res = run_sim(P, CFG, trials=8, seed=seed, partner=partner)
            assert all(r.completed for r in res.records), (partner, seed)
            assert all(r.duration < 8.0 for r in res.records), (partner, seed)


def test_same_seed_same_session_and_seeds_differ():
    a = run_sim(P, CFG, trials=6, seed=5)
    b = run_sim(P, CFG, trials=6, seed=5)
    c = run_sim(P, CFG, trials=6, seed=6)
    assert [r.row() for r in a.records] == [r.row() for r in b.records]
    assert a.records[-1].paths == b.records[-1].paths
    assert [r.row() for r in a.records] != [r.row() for r in c.records]


def test_summary_figures_are_plausible_on_a_short_run():
    s = summarise(run_sim(P, CFG, trials=40, seed=1))
    assert s["trials_completed"] == 40
    assert abs(s["agent_pick_share"] + s["partner_pick_share"] - 1.0) < 1e-9
    assert 0.2 < s["agent_pick_share"] < 0.8
    assert 1.5 < s["trial_time_mean_s"] < 5.0
    assert s["peak_speed_first_half_share"] > 0.8
    assert s["initial_heading_error_mean_deg"] >= 10.0


def test_cli_sim_json_last_line_and_out_dir(tmp_path, capsys):
    rc = cli.main(["sim", "--trials", "6", "--seed", "2", "--json", "--out", str(tmp_path)])
    out = capsys.readouterr().out.strip().splitlines()
    assert rc == 0
    summary = json.loads(out[-1])
    for k in REQUIRED:
        assert k in summary
    assert summary["trials_requested"] == 6 and summary["trials_completed"] == 6 and summary["seed"] == 2
    assert any("human-human" in line for line in out)  # the paper's table is printed
    trials = (tmp_path / "trials.csv").read_text().splitlines()
    assert len(trials) == 7 and trials[0].startswith("trial,")
    assert len((tmp_path / "paths.csv").read_text().splitlines()) > 100


def test_cli_bad_params_file_is_a_clear_error(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[agent.speed]\nC_v = -1.0\n")
    rc = cli.main(["sim", "--trials", "1", "--params", str(f)])
    err = capsys.readouterr().err
    assert rc == 2 and "agent.speed.C_v" in err and "must be > 0" in err and "Traceback" not in err
