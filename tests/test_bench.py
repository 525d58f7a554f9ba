"""The benchmarks run and report what they say they do (figures, not pass/fail on speed)."""

from __future__ import annotations

from papac_net.bench_codec import EXAMPLES, bench_codec
from papac_net.bench_latency import bench_latency


def test_bench_codec_reports_every_example_against_its_baseline():
    out = bench_codec(batches=8, batch=20)
    assert out["bench"] == "codec" and len(out["payloads"]) == len(EXAMPLES)
    for row in out["payloads"]:
        for part in ("decode", "encode", "baseline_unpackb"):
            assert 0 < row[part]["p50_ns"] <= row[part]["p99_ns"], row
        assert row["bytes"] > 0 and row["decode_to_unpackb_p50"] > 0


def test_bench_latency_answers_every_sample_through_a_real_agent():
    out = bench_latency(samples=200, rate_hz=500.0)
    assert out["answered_share"] == 1.0
    for path in ("zenoh_sample_to_setpoint", "zenoh_raw_echo", "udp_echo_floor"):
        fig = out[path]
        assert fig["n"] == 200 and 0 < fig["p50_ms"] <= fig["p99_ms"] <= fig["max_ms"], (path, fig)
    assert out["ratio_to_raw_zenoh"]["p50"] > 0
