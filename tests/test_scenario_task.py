"""``task.ltl`` validation at load time: syntax, unknown propositions, agent indices."""

from __future__ import annotations

import pytest

from secmarl.cli import main
from secmarl.errors import ScenarioError
from secmarl.scenario import load_scenario, loads_scenario

BASE = """format = "secmarl.scenario/1"
name = "t"
kind = "abstract"

[[regions]]
name = "q1"
labels = ["relay"]

[[regions]]
name = "q2"
labels = ["base", "scan"]

[[transitions]]
from = "q1"
to = ["q1", "q2"]

[[transitions]]
from = "q2"
to = ["q1", "q2"]

[[agents]]
name = "d1"
initial = ["q1"]

[[agents]]
name = "d2"
initial = ["q2"]

[task]
ltl = {ltl}
security = "none"
{extra}
"""


def _text(ltl: str, extra: str = "") -> str:
    return BASE.format(ltl=ltl, extra=extra)


def _errors(text: str) -> list[ScenarioError]:
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="t.toml")
    return info.value.errors


def _task_line(text: str) -> int:
    return next(k + 1 for k, line in enumerate(text.splitlines()) if line.startswith("ltl ="))


def test_valid_tasks_load():
    for ltl in ('"G F relay_1 & G F base"', '"F (scan_2 U relay)"', '"G F true"'):
        assert loads_scenario(_text(ltl)).task.ltl == ltl.strip('"')


def test_syntax_error_has_file_line_field_and_caret():
    text = _text('"G F (relay_1 & base"')
    (err,) = _errors(text)
    assert (err.file, err.line, err.field) == ("t.toml", _task_line(text), "task.ltl")
    lines = str(err).splitlines()
    assert "syntax error" in lines[0] and "expected ')'" in lines[0]
    assert lines[1].strip() == "G F (relay_1 & base"
    # the caret sits under the end of the formula (where the ')' is missing)
    assert lines[2].index("^") == len("  G F (relay_1 & base")


def test_unknown_proposition_names_it_and_suggests():
    text = _text('"G F rely_1 & G F base"')
    (err,) = _errors(text)
    assert err.field == "task.ltl" and err.line == _task_line(text)
    first, formula, caret = str(err).splitlines()
    assert "'rely_1'" in first and "did you mean 'relay_1'" in first
    assert "task.allow_unknown" in first
    assert caret.index("^") - 2 == formula.strip().index("rely_1")


def test_agent_index_out_of_range_even_when_unknown_allowed():
    for extra in ("", "allow_unknown = true"):
        errs = _errors(_text('"G F relay_3 & F base_0"', extra))
        msgs = sorted(e.message.splitlines()[0] for e in errs)
        assert len(msgs) == 2, msgs
        assert "names agent 0" in msgs[0] and "names agent 3" in msgs[1]
        assert all("2 agents" in m for m in msgs)


def test_every_problem_is_reported():
    errs = _errors(_text('"G F rely_1 & F relay_5 & G !obstacle"'))
    assert [e.message.splitlines()[0].split(":")[0] for e in errs] == [
        "unknown proposition 'rely_1'",
        "proposition 'relay_5' names agent 5, but the scenario has 2 agents "
        "(use relay_1 .. relay_2)",
        "unknown proposition 'obstacle'",
    ]


def test_allow_unknown_opt_in(capsys, tmp_path):
    text = _text('"G F relay_1 & G !wall"', "allow_unknown = true")
    sc = loads_scenario(text)
    assert sc.task.allow_unknown is True
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["scenario", "check", str(path)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "wall" in err
    with pytest.raises(ScenarioError, match="allow_unknown: must be true or false"):
        loads_scenario(_text('"G F relay_1"', 'allow_unknown = "yes"'))


def test_multiline_formula_points_at_its_line():
    text = _text('"""\nG F relay_1 &\n  G F bse\n"""')
    (err,) = _errors(text)
    assert err.line == _task_line(text) + 2
    assert str(err).splitlines()[1].strip() == "G F bse"


def test_check_and_plan_cli_exit_2(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(_text('"G F rely_1 & F (base"'))
    assert main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{_task_line(path.read_text())}: task.ltl: syntax error" in err
    assert "Traceback" not in err
    path.write_text(_text('"G F rely_1"'))
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert "task.ltl: unknown proposition 'rely_1'" in err and "^" in err


def test_packaged_scenarios_have_valid_tasks():
    from secmarl.scenario import packaged_scenarios

    for name in packaged_scenarios():
        assert load_scenario(name).task.ltl
