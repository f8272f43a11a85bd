"""The timeline of a randomised plan (issue 21): every run with its probability, the
intruder's posterior over time, ``secmarl plan --opacity T --timeline``.

The posterior drawn is checked against values worked out by hand on a toy mixture; the text of
the figure must not overlap and must lie inside the figure.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import matplotlib
import pytest

from secmarl.cli import main
from secmarl.plan.opacity import SearchClass, opacity_plan
from secmarl.plots.timeline import timeline_figure
from secmarl.plots.timeline_mixture import mixture_posteriors, mixture_timeline_figure
from secmarl.scenario import load_scenario

matplotlib.use("Agg")


FAST = SearchClass(laps=(1,), tuples=(2,), anchors=1, shifts=0)  # O_plan, one alike pair


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    return sc, opacity_plan(sc, 0.75, search=FAST)


def _texts(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    out = []
    for t in fig.findobj(matplotlib.text.Text):
        if t.get_visible() and t.get_text().strip():
            out.append((t.get_text(), t.get_window_extent(renderer)))
    return out


def test_posterior_by_hand(case):
    """Two runs shown alike: a 1/4 and a 3/4 run that take turns at the secret."""
    sc, op = case
    assert len(op.runs) == 2
    # every run of this plan shows the same symbols: along either run, at each step, the
    # posterior of agent i is the probability of the runs secret there
    from secmarl.plots.partition import secret_of

    steps = max(len(r.prefix) for r in op.runs) + 2 * op.period
    for read in (0, 1):
        post = mixture_posteriors(sc, op, read, steps)
        for t in range(steps):
            for i in range(2):
                expected = sum(
                    (r.probability for r in op.runs if secret_of(sc, i)[_at(r, t)[i]]),
                    Fraction(0),
                )
                assert post[t][i] == expected
    assert max(max(row) for row in post) == Fraction(3, 4) == op.max_posterior


def _at(r, t):
    return r.prefix[t] if t < len(r.prefix) else r.suffix[(t - len(r.prefix)) % len(r.suffix)]


def test_toy_posterior_drops_when_the_symbols_differ():
    """Runs with different symbols: after they part, the posterior is the survivor's."""
    from types import SimpleNamespace

    sc = load_scenario("two_drones")
    names = [r.name for r in sc.regions]
    q1, q4, q2 = names.index("q1"), names.index("q4"), names.index("q2")  # y1 secret, y1, y2
    a = SimpleNamespace(probability=Fraction(1, 3), prefix=(), suffix=((q1, q4), (q2, q4)))
    b = SimpleNamespace(probability=Fraction(2, 3), prefix=(), suffix=((q4, q4), (q4, q4)))
    op = SimpleNamespace(runs=(a, b), agents=("drone_1", "drone_2"))
    post = mixture_posteriors(sc, op, 0, 3)
    assert [row[0] for row in post] == [Fraction(1, 3), Fraction(0), Fraction(1)]
    post = mixture_posteriors(sc, op, 1, 3)
    assert [row[0] for row in post] == [Fraction(1, 3), Fraction(0), Fraction(0)]


def test_figure_shows_every_run_and_no_text_overlaps(case):
    sc, op = case
    fig = mixture_timeline_figure(sc, op, flown=1)
    texts = _texts(fig)
    words = [s for s, _ in texts]
    for j, r in enumerate(op.runs):
        p = r.probability
        assert any(f"run {j}" in w and f"{p.numerator}/{p.denominator}" in w for w in words)
    assert any("flown" in w for w in words)
    assert any("theta = 0.75" in w for w in words)
    width, height = fig.canvas.get_width_height()  # the Agg canvas of _texts
    boxes = [(s, b) for s, b in texts]
    for s, b in boxes:
        assert b.x0 >= -1 and b.y0 >= -1 and b.x1 <= width + 1 and b.y1 <= height + 1, s
    for (s1, b1), (s2, b2) in itertools.combinations(boxes, 2):
        assert not b1.overlaps(b2) or (b1.width * b1.height == 0), (s1, s2)
    line = fig.axes[1].lines
    drawn = [list(ln.get_ydata()) for ln in line[:2]]
    expected = mixture_posteriors(sc, op, 1, len(drawn[0]))
    assert drawn == [[float(p[i]) for p in expected] for i in range(2)]
    assert type(timeline_figure(sc, op)).__name__ == "Figure"  # dispatches on OpacityPlan


def test_plan_opacity_timeline_writes_the_mixture(tmp_path):
    out = tmp_path / "mix.png"
    assert main(["plan", "example1", "--opacity", "0.75", "--timeline", str(out)]) == 0
    assert out.stat().st_size > 10_000
