"""The recorder's benchmark runs and reports what it says (figures, not pass/fail on speed)."""

from __future__ import annotations

from papac_net.record.bench import MIX, bench_record


def test_bench_record_records_the_session_mix_whole():
    out = bench_record(seconds=2.0, scales=(1.0,))
    (run,) = out["runs"]
    assert out["mix_hz"] == sum(m[3] for m in MIX) == 1680
    # At a session's own rates nothing is lost on loopback: the recorder got every message.
    assert run["recorded"] == run["sent"] > 0.8 * 2.0 * out["mix_hz"] and run["lost"] == 0, run
    assert 0 < run["cpu_s_per_s"] and run["file_mb"] > 0
