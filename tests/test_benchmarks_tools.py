"""The benchmark helpers (``benchmarks/_bench.py``) and the task families of ``benchmarks/plan.py``.

The limited child must come back with a reason, never hang or take the test down: over its CPU
limit (``RLIMIT_CPU``), out of its memory (``RLIMIT_AS``), and with its own CPU time and peak
memory when it finishes.  The families must put the labels and conjuncts they promise into the
generated scenario.
"""

from __future__ import annotations

import io
import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import _bench  # noqa: E402
import plan as plan_bench  # noqa: E402


def _spin() -> dict:
    t = time.process_time()
    while time.process_time() - t < 60:
        pass
    return {"spun": True}


def _hog() -> dict:
    blocks = [bytearray(64 << 20) for _ in range(64)]  # 4 GB, more than the limit
    return {"blocks": len(blocks)}


def _square(x: int) -> dict:
    return {"value": x * x}


def test_run_limited_reports_cpu_and_memory_of_a_finished_child() -> None:
    r = _bench.run_limited(_square, 7, cpu_limit=30, memory_gb=2)
    assert r["ok"] and r["value"] == 49
    assert 0 <= r["cpu"] <= r["child_cpu"] and r["peak_mb"] > 1


def test_run_limited_stops_a_child_over_its_cpu_limit() -> None:
    t = time.monotonic()
    r = _bench.run_limited(_spin, cpu_limit=1, memory_gb=2)
    assert r == {"ok": False, "why": "CPU > 1 s"}
    assert time.monotonic() - t < 30


def test_run_limited_reports_a_child_out_of_memory() -> None:
    r = _bench.run_limited(_hog, cpu_limit=30, memory_gb=1)
    assert r == {"ok": False, "why": "out of memory (> 1 GB)"}


def test_progress_is_silent_with_no_progress_and_verdict_says_met(capsys) -> None:
    class Args:
        no_progress = True

    bar = _bench.progress("x", 3, Args())
    bar.advance()
    bar.close()
    assert not bar.enabled
    assert _bench.verdict(False, "2 of 3") == "verdict: targets NOT met (2 of 3)"
    assert _bench.verdict(None, "done", file=io.StringIO()) == "verdict: done"
    assert capsys.readouterr().out == "verdict: targets NOT met (2 of 3)\n"


def _labels(sc) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in sc.regions:
        for lab in r.labels:
            out[lab] = out.get(lab, 0) + 1
    return out


def test_seq4_family_has_its_four_labels_and_conjuncts() -> None:
    sc = plan_bench._scenario("grid:3x6x6:seq4")
    counts = _labels(sc)
    assert counts["mid"] == 3 and counts["far"] == 3
    assert not any("mid" in r.labels and "far" in r.labels for r in sc.regions)
    conj = sc.task.ltl.split(" & G F ")
    assert len(conj) == 3
    for k in (1, 2, 3):
        assert f"G F (goal_{k} & F (mid_{k} & F (far_{k} & F home_{k})))" in sc.task.ltl


def test_swap_family_pairs_agents_and_leaves_an_odd_one_alone() -> None:
    sc = plan_bench._scenario("grid:5x5x5:swap")
    ltl = sc.task.ltl
    assert "G F (goal_1 & home_2) & G F (home_1 & goal_2)" in ltl
    assert "G F (goal_3 & home_4) & G F (home_3 & goal_4)" in ltl
    assert ltl.endswith("G F goal_5")
    assert sorted(set(re.findall(r"_(\d)", ltl))) == ["1", "2", "3", "4", "5"]


def test_secret_count_suffix() -> None:
    sc = plan_bench._scenario("grid:2x4x4:gf:s5")
    assert sum(r.secret for r in sc.regions) == 5
    assert sum(r.secret for r in plan_bench._scenario("grid:2x4x4").regions) != 5
