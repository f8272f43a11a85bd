"""``secmarl plan``: the plan document, --evaluate, --rollout, --plot and the exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from secmarl.cli import main

PAPER_PLAN = Path(__file__).parent / "data" / "paper_plan.json"


def _json(capsys, argv):
    rc = main(argv)
    out = capsys.readouterr().out
    return rc, json.loads(out)


def test_plan_document_of_the_case_study(capsys):
    rc, doc = _json(capsys, ["plan", "two_drones", "--json"])
    assert rc == 0
    assert doc["format"] == "secmarl.plan/1" and doc["security"] == "AB"
    assert doc["agents"] == ["drone_1", "drone_2"]
    for key in (
        "cost",
        "prefix_cost",
        "suffix_cost",
        "prefix",
        "suffix",
        "copy_prefix",
        "copy_suffix",
        "stats",
        "scenario",
    ):
        assert key in doc
    assert len(doc["copy_prefix"]) == len(doc["prefix"])
    assert len(doc["copy_suffix"]) == len(doc["suffix"])
    st = doc["stats"]
    assert {"product_states", "product_edges", "qps"} <= set(st)
    assert {"qp", "product", "search", "total"} <= set(st["seconds"])
    assert st["qps"] > 0 and st["product_states"] > 0
    assert doc["cost"] == pytest.approx(0.5 * doc["prefix_cost"] + 0.5 * doc["suffix_cost"])


def test_evaluate_round_trips_a_plan_document(capsys, tmp_path):
    rc, doc = _json(capsys, ["plan", "two_drones", "--json"])
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(doc))
    rc, ev = _json(capsys, ["plan", "two_drones", "--evaluate", str(f), "--json"])
    assert rc == 0 and ev["ok"]
    assert ev["cost"] == pytest.approx(doc["cost"])


def test_evaluate_the_papers_plan(capsys):
    rc, doc = _json(capsys, ["plan", "two_drones", "--json"])
    rc, ev = _json(capsys, ["plan", "two_drones", "--evaluate", str(PAPER_PLAN), "--json"])
    assert rc == 0 and ev["ok"]
    assert doc["cost"] <= ev["cost"] + 1e-9


def test_evaluate_a_run_through_the_obstacle_exits_1(capsys, tmp_path):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({"prefix": [["q4", "q4"]], "suffix": [["q5", "q4"], ["q4", "q4"]]}))
    rc = main(["plan", "two_drones", "--evaluate", str(f), "--security", "none"])
    assert rc == 1
    assert "not a run" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("content", "field"),
    [
        ("{not json", "invalid JSON"),
        ('{"prefix": [], "suffix": [["q4"]]}', "suffix[0]"),
        ('{"prefix": [["q4", "nowhere"]], "suffix": [["q4", "q4"]]}', "prefix[0][1]"),
        ('{"prefix": []}', "suffix"),
        ('{"format": "other/9", "prefix": [], "suffix": [["q4", "q4"]]}', "format"),
    ],
)
def test_evaluate_bad_documents_exit_2(capsys, tmp_path, content, field):
    f = tmp_path / "doc.json"
    f.write_text(content)
    rc = main(["plan", "two_drones", "--evaluate", str(f)])
    err = capsys.readouterr().err
    assert rc == 2
    assert field in err and str(f) in err


def test_rollout_and_plot(tmp_path, capsys):
    out, png = tmp_path / "r.jsonl", tmp_path / "p.png"
    assert main(["plan", "two_drones", "--rollout", str(out), "--plot", str(png)]) == 0
    lines = out.read_text().splitlines()
    header = json.loads(lines[0])
    assert header["format"] == "secmarl.rollout/1" and header["loop"] is not None
    assert len(lines) > 10 and png.stat().st_size > 10_000
    from secmarl.verify import verify

    assert verify(out).ok


def test_no_plan_exits_1(capsys, tmp_path):
    text = Path(__file__).parent.joinpath("data", "paper_plan.json")  # any file: not a scenario
    assert text.exists()
    sc = tmp_path / "lonely.toml"
    sc.write_text(
        'format = "secmarl.scenario/1"\nname = "lonely"\nkind = "abstract"\n'
        '[[regions]]\nname = "s"\nobservation = "y"\nsecret = true\n'
        '[[regions]]\nname = "n"\nobservation = "z"\nlabels = ["free"]\n'
        '[[transitions]]\nfrom = "s"\nto = ["s", "n"]\n[[transitions]]\nfrom = "n"\nto = ["n"]\n'
        '[[agents]]\nname = "a1"\ninitial = ["s"]\n[[agents]]\nname = "a2"\ninitial = ["n"]\n'
        '[task]\nltl = "G F free"\nsecurity = "B"\nbeta = 0.5\n'
    )
    rc = main(["plan", str(sc)])
    err = capsys.readouterr().err
    assert rc == 1 and "type_b" in err


def test_unknown_scenario_exits_2(capsys):
    assert main(["plan", "/nonexistent/scenario.toml"]) == 2


def test_plot_of_an_abstract_scenario_exits_2_before_planning(capsys, tmp_path):
    assert main(["plan", "example1", "--plot", str(tmp_path / "x.png")]) == 2
    cap = capsys.readouterr()
    assert "--plot" in cap.err and cap.out == ""
    assert not (tmp_path / "x.png").exists()


def test_abstract_rollout_is_discrete_and_verifies(tmp_path, capsys):
    out = tmp_path / "ex.jsonl"
    assert main(["plan", "example1", "--rollout", str(out)]) == 0
    from secmarl.verify import verify

    assert verify(out).ok


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"security": "C"}, "security"),
        ({"algorithm": "slow"}, "algorithm"),
        ({"beta": 1.5}, "beta"),
    ],
)
def test_plan_rejects_bad_arguments(kwargs, field):
    from secmarl.errors import InputError
    from secmarl.plan import plan
    from secmarl.scenario import load_scenario

    with pytest.raises(InputError) as err:
        plan(load_scenario("example1"), **kwargs)
    assert err.value.field == field


def test_running_out_of_memory_exits_2_without_a_traceback(capsys, monkeypatch):
    """A search that outgrows the machine (the compiled kernel raises MemoryError on bad_alloc)
    is reported like any other bad input: exit 2, a message that says what to bound."""
    import secmarl.plan

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(secmarl.plan, "plan", exhausted)
    assert main(["plan", "two_drones"]) == 2
    err = capsys.readouterr().err
    assert "out of memory" in err and "--max-states" in err and "Traceback" not in err
