"""Every bad command-line value is refused at parse time: one line naming the option and
what is allowed, exit 2, no traceback, nothing started."""

from __future__ import annotations

import pytest

from papac_net import cli

BAD = [
    # (argv, the option named, a word of the reason)
    (["sim", "--trials", "-3"], "--trials", ">= 1"),
    (["sim", "--trials", "0"], "--trials", ">= 1"),
    (["sim", "--trials", "many"], "--trials", "integer"),
    (["sim", "--params", "no-such-params.toml"], "--params", "no readable file"),
    (["sim", "--out", "/proc/nope/out"], "--out", "cannot write"),
    (["fidelity", "--seeds", "0"], "--seeds", ">= 1"),
    (["fidelity", "--workers", "0"], "--workers", ">= 1"),
    (["bench", "loop", "--seconds", "-1"], "--seconds", "> 0"),
    (["bench", "latency", "--samples", "0"], "--samples", ">= 1"),
    (["agent", "--id", "bad/id"], "--id", "[A-Za-z0-9_-]"),
    (["agent", "--actor", "a b"], "--actor", "[A-Za-z0-9_-]"),
    (["agent", "--rate", "0"], "--rate", ">= 1"),
    (["agent", "--rate", "5000"], "--rate", "<= 1000"),
    (["agent", "--stale", "-1"], "--stale", "> 0"),
    (["agent", "--stale", "nan"], "--stale", "> 0"),
    (["agent", "--udp-echo", "99999"], "--udp-echo", "<= 65535"),
    (["agent", "--table", "a/b"], "--table", "[A-Za-z0-9_-]"),
    (["tracker-bridge", "--source", "sim", "--rate", "0"], "--rate", ">= 1"),
    (["tracker-bridge", "--source", "osc", "--osc-port", "99999"], "--osc-port", "<= 65535"),
    (["tracker-bridge", "--source", "replay", "--file", "no-such.csv"], "--file", "no readable file"),
    (["tracker-bridge", "--source", "sim", "--actor", "x*"], "--actor", "[A-Za-z0-9_-]"),
    (["motion-bridge", "--rate", "0"], "--rate", ">= 10"),
    (["motion-bridge", "--actual-every", "0"], "--actual-every", ">= 1"),
    (["motion-bridge", "--id", "$x"], "--id", "[A-Za-z0-9_-]"),
]


@pytest.mark.parametrize("argv,option,reason", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_a_bad_value_is_refused_by_name(argv, option, reason, capsys):
    with pytest.raises(SystemExit) as ei:
        cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert ei.value.code == 2
    assert "Traceback" not in "\n".join(err)
    last = err[-1]
    assert f"argument {option}" in last and reason in last, last


def test_every_option_has_help():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    missing = [
        f"{name} {opt.option_strings or opt.dest}"
        for name, p in sub.choices.items()
        for opt in p._actions
        if opt.help is None and opt.dest != "help"
    ]
    assert missing == []


BAD_TASK_AND_DEMO = [
    (["task", "--trials", "-1"], "--trials", ">= 1"),
    (["task", "--rate", "0"], "--rate", ">= 10"),
    (["task", "--records", "/proc/nope/x.jsonl"], "--records", "cannot write"),
    (["task", "--agent", "a/b"], "--agent", "[A-Za-z0-9_-]"),
    (["task", "--participant", "p 1"], "--participant", "[A-Za-z0-9_-]"),
    (["demo", "--trials", "0"], "--trials", ">= 1"),
    (["demo", "--max-restarts", "-1"], "--max-restarts", ">= 0"),
    (["demo", "--driver", "robot"], "--driver", "invalid choice"),
    (["demo", "--layout", "no-such-layout.toml"], "--layout", "no readable file"),
    (["ctl", "pause", "--table", "*"], "--table", "[A-Za-z0-9_-]"),
]


@pytest.mark.parametrize("argv,option,reason", BAD_TASK_AND_DEMO, ids=[" ".join(b[0]) for b in BAD_TASK_AND_DEMO])
def test_task_and_demo_refuse_bad_values_by_name(argv, option, reason, capsys):
    test_a_bad_value_is_refused_by_name(argv, option, reason, capsys)


BAD_FILES = [
    # (command, option, file text, the key and the reason named in the one line)
    (["sim", "--trials", "1"], "--params", "[agent.speed]\nC_v = 1e9\n", "agent.speed.C_v: must be <= 10"),
    (["sim", "--trials", "1"], "--params", "[human.decision]\nR_s = 70\n", "human.decision.R_s: must be within (0, 3]"),
    (["fidelity", "--seeds", "1"], "--params", "[agent.heading]\nk_g = 1e7\n", "agent.heading.k_g: must be within"),
    (["sim", "--trials", "1"], "--layout", "[protocol]\nblocks = 'two'\n", "protocol.blocks: expected a number"),
]


@pytest.mark.parametrize("argv,option,text,named", BAD_FILES, ids=[b[3].split(":")[0] for b in BAD_FILES])
def test_a_bad_file_is_one_line_naming_key_range_and_value(argv, option, text, named, tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    assert cli.main([*argv, option, str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("papac: configuration error: "), err
    assert named in err[0] and " got " in err[0], err  # the key, the range or the type, and the value


BAD_OTHERS = [
    (["web", "--port", "99999"], "--port", "<= 65535"),
    (["web", "--actor", "a/b"], "--actor", "[A-Za-z0-9_-]"),
    (["web", "--rate", "0"], "--rate", ">= 1"),
    (["play", "--trials", "0"], "--trials", ">= 1"),
    (["play", "--port", "-1"], "--port", ">= 0"),
    (["play", "--driver", "robot"], "--driver", "invalid choice"),
    (["osc-out", "--fps", "0"], "--fps", ">= 1"),
    (["osc-out", "--port", "70000"], "--port", "<= 65535"),
    (["record", "--out", "/proc/nope/run.mcap"], "--out", "cannot write"),
    (["record", "--out", "x.mcap", "--flush", "0"], "--flush", "> 0 and <= 1"),
    (["replay", "no-such.mcap"], "file", "no readable file"),
    (["export", "run", "--csv", "/proc/nope/csv"], "--csv", "cannot write"),
    (["report", "run", "--out", "rep", "--dpi", "5"], "--dpi", ">= 20"),
    (["ctl", "pause", "--timeout", "0"], "--timeout", "> 0"),
]


@pytest.mark.parametrize("argv,option,reason", BAD_OTHERS, ids=[" ".join(b[0]) for b in BAD_OTHERS])
def test_the_other_subcommands_refuse_bad_values_by_name(argv, option, reason, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing an option makes lands in the checkout
    test_a_bad_value_is_refused_by_name(argv, option, reason, capsys)
