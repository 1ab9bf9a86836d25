"""Short soak (tools/soak.py): ~500 random requests from 3 rclpy clients (2 service, 1 action)
against a fresh node of its own: nothing lost, every reply right for its request, the node's
resident memory flat after warm-up, latency p50/p99 printed.

The full run is `tools/soak.py` (10,000 requests); docs/reliability.md has its figures and the
measured runs behind the bounds here.
"""
import os
import re
import sys
from pathlib import Path

import conftest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
import soak  # noqa: E402

# Its own domain, away from the session node (DOMAIN_ID), test_execute (+50) and
# test_lifecycle (+102, +115).
DOMAIN = int(os.environ.get("TRAY_TRANSPORT_SOAK_DOMAIN", conftest.DOMAIN_ID + 53))

REQUESTS = 500
# dp requests take 5-50 s each on this 2-core machine (the joint-limit fit plans several
# times), so the short run has no random dp requests; instead it starts with one short (0.05-
# 0.2 m) dp request per client, all three at once, which also puts the memory high-water mark
# of the planning threads (the node keeps ~10-15 MiB of it after trimming) before the warm-up.
PRIME_DP = 3
DP_FRACTION = 0.0
# Memory: sampled every 50 replies, 0.2 s after the last reply with none in flight, from reply
# 200 on (by then the reply writers, the action's kept results and the planning threads'
# arenas are in use), each sample after every client's 10 small flush requests (tools/soak.py
# --flush: without it single samples moved by +-3 MiB with the sizes of the last plans,
# 0.02-0.6 MB each). Growth is tools/soak.py's: the highest median of 3 consecutive
# samples over the median of the first 3; a leak or pages pinned after dp requests raise every
# later sample. Bound: issue 12's 10 %. Measured on this test's runs (2026-12-15,
# docs/reliability.md): without the flush +0.0 to +5.3 % in seven runs and +10.3 % once (a
# series, run 4: single samples up to +14.7 %); with it +0.0 to +0.1 % in five runs (single
# samples at most +3.9 %). The leak fixed in vendor/rustdds would add ~40 MiB (+120 %).
RSS_EVERY = 50
RSS_WARMUP = 200
RSS_GROWTH = 0.10
# Per-call timeouts: non-dp replies took at most ~0.3 s in the measured runs, dp ones at
# most ~60 s under full load; a reply later than this counts as lost.
TIMEOUT = 30.0
# Path refusals: measured 74 of 500 requests, the shortest 0.376 m (seed 7); bounds with margin.
PATH_REFUSAL_MIN_DISTANCE = 0.3  # m
PATH_REFUSAL_MAX_SHARE = 0.2
DP_TIMEOUT = 120.0


def test_soak_short(node_binary, capsys):
    argv = [
        "--requests", str(REQUESTS), "--clients", "3", "--action-clients", "1", "--seed", "7",
        "--domain", str(DOMAIN), "--node", str(node_binary), "--config", str(conftest.tray_config.config_path()),
        "--dp-fraction", str(DP_FRACTION), "--prime-dp", str(PRIME_DP), "--rss-every", str(RSS_EVERY), "--rss-warmup", str(RSS_WARMUP),
        "--rss-growth", str(RSS_GROWTH), "--timeout", str(TIMEOUT), "--dp-timeout", str(DP_TIMEOUT),
    ]
    args = soak.parser().parse_args(argv)
    lines = []
    res = soak.run_soak(args, out=lines.append)
    with capsys.disabled():
        print("\n" + "\n".join(lines))
    assert res.answered + len(res.lost) == REQUESTS + PRIME_DP
    assert not res.lost, f"{len(res.lost)} requests lost: {res.lost[:5]}"
    assert not res.wrong, f"{len(res.wrong)} wrong replies: {res.wrong[:5]}"
    assert not res.fit_refusals, f"{len(res.fit_refusals)} valid requests refused: {res.fit_refusals[:3]}"
    # Path refusals (the pose leaves the reach of the IK with q7 held, a position limit or a
    # singularity on the way) are real impossibilities; tests/pipeline.rs asserts no other kind
    # exists. Measured for this seed (2026-12-15): 74 of 447 valid requests, all 0.376 m or
    # longer. A short one, or many more, would mean the path check or the IK regressed.
    short = [r for r in res.path_refusals if float(re.search(r", ([0-9.]+) m\)", r).group(1)) < PATH_REFUSAL_MIN_DISTANCE]
    assert not short, f"path refusals of short moves: {short[:3]}"
    assert len(res.path_refusals) <= PATH_REFUSAL_MAX_SHARE * REQUESTS, f"{len(res.path_refusals)} path refusals"
    assert res.growth is not None, "no RSS samples after the warm-up"
    assert res.growth <= RSS_GROWTH, f"RSS grew {res.growth * 100:.1f} % after {RSS_WARMUP} replies"
    for group in ("sampling", "scurve", "invalid", "service", "action"):
        assert res.latencies.get(group), f"no {group} replies measured"
    assert res.passed, res.failures
