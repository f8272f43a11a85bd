"""The timeline of the security argument: cells, equal observations, Type-B witnesses."""

from __future__ import annotations

import matplotlib
import pytest

from secmarl.cli import main
from secmarl.plan import plan
from secmarl.plots.timeline import timeline_figure, type_b_witnesses
from secmarl.scenario import load_scenario

matplotlib.use("Agg")


def _cells(ax) -> list[tuple[float, float, str]]:
    return [(t.get_position()[0], t.get_position()[1], t.get_text()) for t in ax.texts]


@pytest.mark.parametrize("name", ["two_drones", "example1", "warehouse_3drones"])
def test_timeline_shows_every_step_of_real_and_copy(name):
    sc = load_scenario(name)
    p = plan(sc, security="AB")
    fig = timeline_figure(sc, p)
    ax = fig.axes[0]
    real = list(p.prefix) + list(p.suffix)
    copy = list(p.copy_prefix) + list(p.copy_suffix)
    cells = _cells(ax)
    names = [r.name for r in sc.regions]
    for j in range(len(real)):
        column = [c for x, _, c in cells if abs(x - j) < 1e-9]
        for i in range(len(sc.agents)):
            assert names[real[j][i]] in column and names[copy[j][i]] in column
    # the copy has the real run's observations at every step: '=' between the rows
    assert sum(c == "=" for _, _, c in cells) == len(real) * len(sc.agents)
    assert not any(c == "≠" for _, _, c in cells)
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels[:4] == [
        f"{sc.agents[0].name} real",
        "H(real)",
        "H(copy)",
        f"{sc.agents[0].name} copy",
    ]
    texts = [c for *_, c in cells]
    assert any("suffix lap" in t for t in texts)
    assert (len(p.prefix) > 0) == ("prefix" in texts)


def test_type_b_witnesses_against_definition_6():
    sc = load_scenario("example1")  # (A,B): both secret, observations differ -> both uncovered
    idx = sc.region_index
    wit = type_b_witnesses(sc, (idx("A"), idx("B")))
    assert wit == [(0, None), (1, None)] or all(b is None for _, b in wit)
    wit = type_b_witnesses(sc, (idx("E"), idx("B")))  # the paper's secure example, step 2
    assert wit == [(1, 0)]


def test_plan_and_demo_write_the_timeline(tmp_path, capsys):
    out = tmp_path / "t.png"
    assert main(["plan", "example1", "--security", "AB", "--timeline", str(out)]) == 0
    assert out.stat().st_size > 5000
    capsys.readouterr()
