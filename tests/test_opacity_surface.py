"""Issue 21 on the user surfaces: ``plan(..., opacity=)``, ``secmarl plan --opacity`` (the
``secmarl.plan/1`` fields ``policy`` and ``opacity``) and ``secmarl verify --policy``."""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.cli import main
from secmarl.errors import ArgumentTypeError, InputError
from secmarl.ltl import translate
from secmarl.plan import plan
from secmarl.plan.opacity import OpacityPlan, opacity_plan

EXAMPLE1 = Path(__file__).resolve().parents[1] / "envs" / "scenarios" / "example1.toml"


def _toy():
    """One agent, A (y) -> B (z, secret) or C (z) -> A: a secret visit hidden by a decoy."""
    w = WTS(
        agent="a1",
        states=("A", "B", "C"),
        initial=(0,),
        transitions=(
            Transition(0, 1, 1.0),
            Transition(0, 2, 2.0),
            Transition(1, 0, 1.0),
            Transition(2, 0, 2.0),
        ),
        labels=(frozenset(), frozenset({"s"}), frozenset({"s"})),
        observations=("y", "z", "z"),
        secret=(False, True, False),
    )
    return {"security": "none", "wts": [w], "automaton": translate("G F s"), "beta": 0.5}


# -- plan(..., opacity=) ---------------------------------------------------------------------


def test_plan_opacity_returns_the_randomised_plan():
    toy = _toy()
    det = plan(None, **toy)
    assert 1 in [q[0] for q in det.suffix] and 2 not in [q[0] for q in det.suffix]  # via B only
    op = plan(None, opacity=0.5, **toy)
    assert isinstance(op, OpacityPlan)
    assert op.max_posterior == Fraction(1, 2) and op.theta == 0.5
    assert sorted(r.probability for r in op.runs) == [Fraction(1, 2), Fraction(1, 2)]
    assert op.deterministic_cost == det.cost < op.cost
    direct = opacity_plan(None, 0.5, **toy)
    assert direct.cost == pytest.approx(op.cost) and direct.max_posterior == op.max_posterior
    again = plan(None, opacity=None, **toy)  # without opacity nothing changes
    assert (again.prefix, again.suffix, again.cost) == (det.prefix, det.suffix, det.cost)


@pytest.mark.parametrize(
    ("value", "error"),
    [
        (True, ArgumentTypeError),
        ("0.5", ArgumentTypeError),
        ([0.5], ArgumentTypeError),
        (0, InputError),
        (1, InputError),
        (1.5, InputError),
        (-0.1, InputError),
        (math.nan, InputError),
    ],
)
def test_plan_opacity_must_be_a_number_in_the_open_unit_interval(value, error):
    with pytest.raises(error) as info:
        plan(None, opacity=value, **_toy())
    assert info.value.field == "opacity"


@pytest.mark.parametrize(
    ("option", "named"),
    [
        ({"algorithm": "paper"}, "algorithm='paper'"),
        ({"objective": "run"}, "objective='run'"),
        ({"copies": "task-safe"}, "copies='task-safe'"),
        ({"objective": "run", "copies": "task-safe"}, "objective='run', copies='task-safe'"),
    ],
)
def test_plan_opacity_refuses_the_options_it_does_not_support(option, named):
    with pytest.raises(InputError, match=named) as info:
        plan(None, opacity=0.5, **_toy(), **option)
    assert info.value.field == "opacity"


def test_plan_opacity_with_any_order_crossings_is_refused():
    with pytest.raises(InputError, match="crossing='any-order'"):
        plan(None, opacity=0.5, crossing="any-order", **_toy())


# -- secmarl plan --opacity ------------------------------------------------------------------


@pytest.fixture(scope="module")
def documents(tmp_path_factory):
    """``plan two_drones --opacity 0.5 --json --rollout`` (its first run) and the
    deterministic plan's document and rollout, run once."""
    import contextlib
    import io

    d = tmp_path_factory.mktemp("opacity")
    out = {}
    for key, extra in (("opacity", ["--opacity", "0.5"]), ("deterministic", [])):
        buf = io.StringIO()
        rollout = d / f"{key}.jsonl"
        with contextlib.redirect_stdout(buf):
            assert main(["plan", "two_drones", "--json", "--rollout", str(rollout), *extra]) == 0
        path = d / f"{key}.json"
        path.write_text(buf.getvalue())
        out[key] = (path, json.loads(buf.getvalue()), rollout)
    return out


def test_plan_document_gains_policy_and_opacity_nothing_renamed(documents):
    _, doc, _ = documents["opacity"]
    _, det, _ = documents["deterministic"]
    assert set(det) <= set(doc) and set(doc) - set(det) == {"policy", "opacity"}
    assert doc["format"] == "secmarl.plan/1" and set(doc["stats"]) == set(det["stats"])
    runs = doc["policy"]
    assert len(runs) == 2 and sum(Fraction(r["probability_exact"]) for r in runs) == 1
    for r in runs:
        assert {"probability", "prefix", "suffix", "copy_prefix", "copy_suffix"} <= set(r)
        assert r["probability"] == float(Fraction(r["probability_exact"]))
        assert all(q[0].startswith("q") and len(q) == 2 for q in r["prefix"] + r["suffix"])
    # the top-level lasso is the policy's first run; the costs are the policy's expected J
    for key in ("prefix", "suffix", "copy_prefix", "copy_suffix"):
        assert doc[key] == runs[0][key]
    o = doc["opacity"]
    assert o["theta"] == 0.5 and o["max_posterior"] == 0.5 and o["max_posterior_exact"] == "1/2"
    assert (
        doc["cost"] == o["cost"] == pytest.approx(sum(r["probability"] * r["cost"] for r in runs))
    )
    assert o["deterministic_cost"] == pytest.approx(det["cost"]) and o["runs"] == 2


def test_plan_document_policy_posterior_recomputed_by_any_tool(documents):
    """The posterior from the document alone: the runs grouped by observation prefix."""
    from secmarl.abstraction import build_wts
    from secmarl.scenario import load_scenario

    _, doc, _ = documents["opacity"]
    wts = build_wts(load_scenario("two_drones"))
    runs = [(Fraction(r["probability_exact"]), r["prefix"], r["suffix"]) for r in doc["policy"]]

    def at(run, t):
        _, pre, suf = run
        return pre[t] if t < len(pre) else suf[(t - len(pre)) % len(suf)]

    horizon = max(len(r[1]) for r in runs) + 2 * math.lcm(*(len(r[2]) for r in runs))
    peak = Fraction(0)
    for t in range(horizon):
        groups: dict = {}
        for run in runs:
            obs = tuple(
                tuple(w.observations[w.index(q)] for w, q in zip(wts, at(run, s), strict=True))
                for s in range(t + 1)
            )
            groups.setdefault(obs, []).append(run)
        for group in groups.values():
            mass = sum(r[0] for r in group)
            for i, w in enumerate(wts):
                secret = sum(r[0] for r in group if w.secret[w.index(at(r, t)[i])])
                peak = max(peak, secret / mass)
    assert peak == Fraction(doc["opacity"]["max_posterior_exact"]) == Fraction(1, 2)


def test_plan_opacity_human_output_lists_runs_and_bound(capsys):
    assert main(["plan", str(EXAMPLE1), "--opacity", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "randomised secure plan" in out and "posterior bound theta 0.5" in out
    assert "run 0: probability 1/1" in out


def test_plan_opacity_without_a_policy_meeting_theta_exits_1(tmp_path, capsys):
    text = EXAMPLE1.read_text()
    text = text.replace('ltl = "G F base"', 'ltl = "G F data_1"').replace(
        'security = "AB"', 'security = "none"'
    )
    path = tmp_path / "data.toml"
    path.write_text(text)
    assert main(["plan", str(path), "--opacity", "0.5", "--json"]) == 1
    err = capsys.readouterr().err
    assert "no plan" in err and "smallest feasible theta within it is 1" in err
    assert "stage: opacity" in err


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--opacity", "0"], "--opacity"),
        (["--opacity", "1"], "--opacity"),
        (["--opacity", "half"], "--opacity"),
        (["--opacity", "0.5", "--algorithm", "paper"], "algorithm='paper'"),
        (["--opacity", "0.5", "--plot", "x.png"], "--plot"),
        (["--opacity", "0.5", "--evaluate", "x.json"], "--evaluate"),
    ],
)
def test_plan_opacity_bad_input_exits_2(args, named, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("x.json").write_text("{}")
    with pytest.raises(SystemExit) if args[1] in ("0", "1", "half") else _nothing():
        assert main(["plan", str(EXAMPLE1), *args]) == 2
    assert named in capsys.readouterr().err


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


# -- secmarl verify --policy -----------------------------------------------------------------


def test_verify_policy_scores_a_run_of_the_policy(documents, capsys):
    path, _, rollout = documents["opacity"]
    assert main(["verify", str(rollout), "--policy", str(path), "--json"]) == 0
    verdict = json.loads(capsys.readouterr().out)
    s = verdict["policy"]
    assert verdict["ok"] and s["ok"] and s["consistent"] and s["plan"] == str(path)
    assert s["theta"] == 0.5 and s["max_posterior_exact"] == "1/2"
    assert s["agent"] in ("drone_1", "drone_2") and s["step"] >= 0
    assert s["record"] == s["step"] * s["samples_per_step"] and s["samples_per_step"] == 40
    assert max(max(row) for row in s["posteriors"]) == 0.5
    assert {"ltl", "type_a", "type_b", "path"} <= set(verdict)  # nothing renamed
    assert main(["verify", str(rollout), "--policy", str(path)]) == 0
    assert "largest posterior 1/2" in capsys.readouterr().out


def test_verify_policy_above_theta_or_off_support_exits_1(documents, tmp_path, capsys):
    path, doc, rollout = documents["opacity"]
    strict = tmp_path / "strict.json"
    strict.write_text(json.dumps({**doc, "opacity": {**doc["opacity"], "theta": 0.4}}))
    assert main(["verify", str(rollout), "--policy", str(strict), "--json"]) == 1
    s = json.loads(capsys.readouterr().out)["policy"]
    assert s["consistent"] and s["max_posterior"] == 0.5 > s["theta"] and not s["ok"]
    _, _, det_rollout = documents["deterministic"]  # the deterministic plan: not a run of it
    assert main(["verify", str(det_rollout), "--policy", str(path), "--json"]) == 1
    v = json.loads(capsys.readouterr().out)
    assert v["type_a"]["verdict"] == "secure" and not v["ok"]
    assert not v["policy"]["consistent"] and v["policy"]["left_support_at"] is not None


def test_verify_policy_refuses_a_document_without_policy(documents, capsys):
    det_path, _, rollout = documents["deterministic"]
    assert main(["verify", str(rollout), "--policy", str(det_path)]) == 2
    err = capsys.readouterr().err
    assert str(det_path) in err and '"policy"' in err


def test_score_rollout_library(documents):
    from secmarl.verify.policy import score_rollout

    path, doc, rollout = documents["opacity"]
    a, b = score_rollout(rollout, None, doc), score_rollout(rollout, None, path)
    assert a.to_dict() | {"plan": None} == b.to_dict() | {"plan": None}
    assert a.ok and a.max_posterior == 0.5 and a.runs == 2


def test_verify_policy_scores_the_step_flag_when_the_policy_covers_it(tmp_path, capsys):
    """A flag-aware policy is scored as the flag-aware intruder sees the log; the same log
    against the symbols-only policy, read with the flag, exposes drone_1 (posterior 1)."""
    import contextlib
    import io

    docs = {}
    for key, extra in (("flags", ["--observe-switches"]), ("symbols", [])):
        buf = io.StringIO()
        rollout = tmp_path / f"{key}.jsonl"
        argv = ["plan", "two_drones", "--json", "--rollout", str(rollout), "--opacity", "0.5"]
        with contextlib.redirect_stdout(buf):
            assert main([*argv, *extra]) == 0
        path = tmp_path / f"{key}.json"
        path.write_text(buf.getvalue())
        docs[key] = (path, json.loads(buf.getvalue()), rollout)
    path, doc, rollout = docs["flags"]
    assert doc["opacity"]["observe_switches"] is True
    assert main(["verify", str(rollout), "--policy", str(path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)["policy"]
    assert s["switches"] and s["ok"] and s["consistent"] and s["max_posterior"] <= 0.5
    path, doc, rollout = docs["symbols"]
    assert main(["verify", str(rollout), "--policy", str(path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)["policy"]
    assert not s["switches"] and s["max_posterior"] == 0.5
    flagged = tmp_path / "symbols-read-with-flags.json"
    flagged.write_text(json.dumps({**doc, "opacity": {**doc["opacity"], "observe_switches": True}}))
    assert main(["verify", str(rollout), "--policy", str(flagged), "--json"]) == 1
    s = json.loads(capsys.readouterr().out)["policy"]
    assert s["switches"] and s["consistent"] and s["max_posterior"] == 1.0 and not s["ok"]
