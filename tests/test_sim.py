"""The closed loop in one process: completion, liveness over seeds, determinism, the CLI."""

import json
import math

from papac_net import cli
from papac_net.model import ModelParams
from papac_net.sim import progress_times, run_sim, summarise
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


def test_progress_times_on_a_line_and_after_a_turn():
    line = [(0.1 * k, 0.1 * k, 0.0, 0.0) for k in range(11)]  # 1 m in 1 s at a steady speed
    a, b = progress_times(line, 0.0, 1.0)
    assert abs(a - 0.4) < 1e-9 and abs(b - 0.7) < 1e-9  # first samples at or past 1/3 and 2/3
    # The same end point after first backing off 0.2 m: each third is reached later.
    back = [(0.1 * k, -0.1 * k, 0.0, 0.0) for k in range(3)]
    turn = back + [(0.2 + 0.1 * k, -0.2 + 0.1 * k, 0.0, 0.0) for k in range(1, 13)]
    c, d = progress_times(turn, 0.0, 1.4)
    assert c > a and d > b
    assert all(math.isnan(x) for x in progress_times(line, 2.0, 3.0))


def test_reach_and_carry_times_add_up_to_the_trials_they_come_from():
    res = run_sim(P, CFG, trials=30, seed=4)
    s = summarise(res)
    for who, actor in (("agent", "papac"), ("partner", "partner")):
        mine = [r for r in res.records if r.completed and r.first_picker == actor and not r.passes]
        assert mine, who
        whole = sum(r.duration for r in mine) / len(mine)
        assert abs(s[f"{who}_reach_s"] + s[f"{who}_carry_s"] - whole) < 1e-9
        for phase in ("reach", "carry"):
            third, two_thirds = s[f"{who}_{phase}_thirds_s"]
            assert 0.0 < third < two_thirds < s[f"{who}_{phase}_s"], (who, phase)
