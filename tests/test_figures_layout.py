"""Figure layout as a reader sees it (issue 24, Figures): no text over text, nothing clipped.

Every figure is rendered on the Agg canvas; each visible ``Text`` artist's window extent is
collected (:func:`secmarl.plots.labels.text_boxes`) and checked pairwise for overlaps and against
the figure's edges; legends must lie inside the figure.  Also: real and copy paths both visible,
the start marker filled, allowed copies in obstacles and secrets explained, obstacles grey,
transitions and self-loops in the partition's legend, the GIF's frame rate exact and its status box
in words, the robustness curves inside [0, 1].
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

import secmarl.plots.partition as partition
from secmarl.abstraction import build_wts
from secmarl.cli import main
from secmarl.plots import style
from secmarl.plots.labels import outside, overlaps, renderer_of, text_boxes
from secmarl.plots.paths import PathSet, draw_agent_paths, trajectories_figure
from secmarl.scenario import load_scenario

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]
PAPER_PLAN = ROOT / "tests" / "data" / "paper_plan.json"


def assert_readable(fig) -> None:
    """No two texts overlap, every text and legend is inside the figure."""
    r = renderer_of(fig)
    fig.canvas.draw()
    boxes = text_boxes(fig, r)
    assert len(boxes) > 5
    assert overlaps(boxes) == []
    assert outside(fig, boxes) == []
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    for leg in legends + list(fig.legends):
        b = leg.get_window_extent(r)
        assert b.x0 >= -0.5 and b.y0 >= -0.5, b
        assert b.x1 <= fig.bbox.width + 0.5 and b.y1 <= fig.bbox.height + 0.5, b


@pytest.fixture
def captured(monkeypatch):
    """The figures the CLI saves (``secmarl.plots.partition.save_figure`` spied on)."""
    figs = []
    save = partition.save_figure

    def spy(fig, path, dpi=120):
        figs.append(fig)
        save(fig, path, dpi=dpi)

    monkeypatch.setattr(partition, "save_figure", spy)
    return figs


def _time_labels(fig):
    return [t for t in fig.findobj(matplotlib.text.Annotation) if " s" in t.get_text()]


def test_plan_plot_has_no_text_over_text(tmp_path, captured):
    assert main(["plan", "two_drones", "--plot", str(tmp_path / "plan.png")]) == 0
    (fig,) = captured
    assert_readable(fig)
    labels = _time_labels(fig)
    assert any("q3" in t.get_text() for t in labels)  # the label that sat on "q3 inspect"
    r = renderer_of(fig)
    for t in labels:  # inside its panel
        b, a = matplotlib.text.Text.get_window_extent(t, r), t.axes.get_window_extent(r)
        assert a.x0 - 1 <= b.x0 and b.x1 <= a.x1 + 1 and a.y0 - 1 <= b.y0 and b.y1 <= a.y1 + 1


def test_comparison_figure_panels_c_d_have_no_text_over_text(tmp_path, captured):
    out = tmp_path / "fig2.png"
    assert main(["plan", "two_drones", "--plot", str(out), "--compare-with", str(PAPER_PLAN)]) == 0
    (fig,) = captured
    assert len(fig.axes) == 4
    assert_readable(fig)
    with Image.open(out) as im:  # saved as laid out: the frozen layout's size at 120 dpi
        w, h = fig.get_size_inches()
        assert im.size == (round(w * 120), round(h * 120))


def test_verify_plot_has_no_text_over_text(tmp_path, captured):
    log = tmp_path / "run.jsonl"
    assert main(["plan", "two_drones", "--rollout", str(log)]) == 0
    assert main(["verify", str(log), "--plot", str(tmp_path / "run.png")]) == 0
    assert_readable(captured[-1])


def _wide_user_scenario():
    from secmarl.scenario.generate import grid_scenario

    return grid_scenario(1, 7, 2, n_obstacles=1, n_secret=1, seed=3, name="strip")


def _through_everything(sc, agent_start: int):
    """A real path that stays at its start; a copy through every cell (obstacle, secret)."""
    c = np.array([r.polytope.centroid for r in sc.regions])
    order = np.argsort(c[:, 0])
    pts = np.concatenate(
        [np.linspace(c[a], c[b], 10) for a, b in zip(order[:-1], order[1:], strict=True)]
    )
    T = len(pts)
    real = np.repeat(c[agent_start][None], T, axis=0)
    x = np.stack([real, real], axis=1)
    return PathSet("synthetic", np.arange(T) * 0.4, x, np.stack([pts, pts], axis=1))


@pytest.mark.parametrize("kind", ["wide", "two_drones"])
def test_allowed_copies_are_explained_and_the_legend_is_not_clipped(kind):
    sc = _wide_user_scenario() if kind == "wide" else load_scenario("two_drones")
    start = sc.region_index(sc.agents[0].initial[0])
    paths = _through_everything(sc, start)
    fig = trajectories_figure(sc, paths, title="a user's scenario")
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(s.startswith("copy in the obstacle: allowed") for s in labels)
    assert any(s.startswith("copy in a secret region: allowed") for s in labels)
    assert_readable(fig)


def test_real_and_copy_paths_both_visible_and_start_marker_filled():
    from matplotlib.figure import Figure

    sc = load_scenario("two_drones")
    c = sc.regions[sc.region_index("q4")].polytope.centroid
    d = sc.regions[sc.region_index("q6")].polytope.centroid
    line = np.linspace(c, d, 40)
    x = np.stack([line, line], axis=1)
    x[:15] = c  # waits at the start
    ax = Figure().add_subplot()
    draw_agent_paths(ax, sc, 0, PathSet("same", np.arange(40) * 0.4, x, x.copy()))
    real, copy = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 40]
    assert copy.get_zorder() > real.get_zorder()  # the copy on top ...
    assert copy.get_linewidth() < 0.5 * real.get_linewidth()  # ... narrower, inside the real one
    assert copy.get_linestyle() != "-"
    effects = copy.get_path_effects()
    assert effects and to_rgb(effects[0]._gc["foreground"]) == (1.0, 1.0, 1.0)  # white outline
    start = next(ln for ln in ax.get_lines() if ln.get_marker() == "^")
    wait = next(ln for ln in ax.get_lines() if ln.get_marker() == "o" and ln.get_mfc() != "none")
    assert to_rgb(start.get_mfc()) == to_rgb(style.agent_colour(0))  # filled ...
    assert to_rgb(start.get_mec()) == (0.0, 0.0, 0.0)  # ... with a dark edge ...
    assert to_rgb(wait.get_mfc()) != to_rgb(start.get_mfc())  # ... on a lighter wait circle


def test_obstacle_is_grey_all_over_and_contacts_stay_visible():
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    sc = load_scenario("two_drones")
    q5 = sc.regions[sc.region_index("q5")]
    ax = Figure().add_subplot()
    partition.draw_partition(ax, sc)
    grey = [p for p in ax.patches if isinstance(p, Polygon) and p.get_fill()]
    grey = [p for p in grey if to_rgb(p.get_facecolor()) == to_rgb(style.OBSTACLE_COLOUR)]
    assert len(grey) == 1
    r, g, b = to_rgb(style.OBSTACLE_COLOUR)
    assert r == g == b and 0.5 < r < 0.8  # grey, as in the paper, not a dark inset
    np.testing.assert_allclose(grey[0].get_xy()[:-1], q5.polytope.vertices)  # no margin
    fills = [p for p in ax.patches if isinstance(p, Polygon) and p.get_fill()]
    assert all(p.get_zorder() < 1.5 for p in fills)
    outlines = [
        p
        for p in ax.patches
        if isinstance(p, Polygon) and not p.get_fill() and p.get_zorder() == 1.5
    ]
    assert len(outlines) == len(sc.regions)  # every outline over every fill: (1.5, 3.5) shows
    legend = {
        t.get_text(): h
        for t, h in zip(ax.get_legend().get_texts(), ax.get_legend().legend_handles, strict=True)
    }
    assert to_rgb(legend["obstacle (obs)"].get_facecolor()) == to_rgb(style.OBSTACLE_COLOUR)
    assert any(t.get_text().endswith("observation y1") for t in ax.texts)  # what it shows


def test_partition_legend_has_transitions_and_self_loops():
    from matplotlib.patches import FancyArrowPatch

    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    fig = partition.figure_of(sc, wts)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "transition (feasibility proven by a QP)" in labels
    assert "self-loop: may stay (QP-checked)" in labels
    arrows = [p for p in ax.patches if isinstance(p, FancyArrowPatch)]
    loops = {t.source for w in wts for t in w.transitions if t.source == t.target}
    moves = {(t.source, t.target) for w in wts for t in w.transitions if t.source != t.target}
    assert loops and len(arrows) == len(moves) + len(loops)
    assert_readable(fig)


# ---------------------------------------------------------------------------- GIF


def test_gif_frame_rate_is_exact_and_documented(tmp_path):
    import secmarl.cli.demo as demo

    assert 1000 % demo.GIF_FPS == 0 and (1000 // demo.GIF_FPS) % 10 == 0
    frames = [np.zeros((20, 30, 3), dtype=np.uint8) for _ in range(7)]
    for k, f in enumerate(frames):  # all different (PIL merges equal frames)
        f[:, 3 * k : 3 * k + 3] = 255
    demo._write_gif(tmp_path / "a.gif", frames, fps=demo.GIF_FPS)
    with Image.open(tmp_path / "a.gif") as gif:
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
    assert durations == [1000 // demo.GIF_FPS] * 7
    assert len(durations) * 1000 / sum(durations) == demo.GIF_FPS
    with pytest.raises(ValueError, match="exactly 15 fps"):
        demo._write_gif(tmp_path / "b.gif", frames, fps=15)  # 66.7 ms: not in 1/100 s
    doc = (ROOT / "docs" / "figures.md").read_text(encoding="utf-8")
    assert f"{demo.GIF_FPS} frames per second" in doc and "15 frames per second" not in doc


@pytest.fixture
def start_frame():
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.intruder import IntruderObservationWrapper
    from secmarl.envs.render import Renderer

    base = secure_drones_v0.parallel_env(scenario="two_drones", render_mode="rgb_array")
    env = IntruderObservationWrapper(base, wts=build_wts(load_scenario("two_drones")))
    env.reset(seed=0)
    raw = env.unwrapped
    raw.render_copies = np.repeat(raw.x[None], 5, axis=0)
    r = Renderer(raw)
    r.draw(raw)
    yield raw, r
    env.close()


def test_gif_start_frame_is_readable(start_frame):
    raw, r = start_frame
    status = r.status
    assert "automaton states" not in status and "copy in {" not in status
    assert "copy = real" in status and "on one point" in status
    assert "accepting visits so far" in status and "not yet:" in status
    assert "intruder's candidates for the copy: q4" in status
    title = r._title.get_text()
    assert title.startswith("two_drones at t = 0.0 s") and "Type-A" in title and "Type-B" in title
    np.testing.assert_allclose(raw.x[0], raw.x[1])  # both drones start on one point ...
    renderer = r.fig.canvas.get_renderer()
    p = [d.get_transform().transform(np.column_stack(d.get_data()))[0] for d in r._dots]
    assert np.linalg.norm(p[0] - p[1]) > 6  # ... and are drawn apart (pixels)
    c = [d.get_transform().transform(np.column_stack(d.get_data()))[0] for d in r._copies]
    np.testing.assert_allclose(c, p)  # each copy ring around its own drone
    boxes = text_boxes(r.fig, renderer)
    assert overlaps(boxes) == [] and outside(r.fig, boxes) == []
    legend = r._side.get_legend().get_window_extent(renderer)
    assert r._text.get_window_extent(renderer).y1 <= legend.y0


def test_gif_status_names_the_copys_region_apart_from_the_intruders_candidates(start_frame):
    raw, r = start_frame
    sc = raw.scenario
    q6 = sc.regions[sc.region_index("q6")].polytope.centroid
    raw.render_copies = np.repeat(np.stack([q6, raw.x[1]])[None], 5, axis=0)
    r.draw(raw)
    status = r.status.splitlines()
    k = next(j for j, s in enumerate(status) if s.startswith("drone_1 in q4"))
    assert status[k + 1].strip() == "copy in q6"
    assert "intruder's candidates for the copy" in status[k + 2]


# ---------------------------------------------------------------------------- robustness


def test_robustness_curves_lie_in_the_unit_interval_and_say_what_they_measure():
    spec = importlib.util.spec_from_file_location(
        "robustness", ROOT / "benchmarks" / "robustness.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    results = json.loads((ROOT / "benchmarks" / "robustness_two_drones.json").read_text())
    fig = mod.figure(results)
    ax = fig.axes[0]
    for line in ax.get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        assert y.min() >= 0.0 and y.max() <= 1.0
    assert "verifier accepts" in ax.get_title() and "20 seeds" in ax.get_title()
    leg = ax.get_legend()
    texts = [t.get_text() for t in leg.get_texts()]
    assert any("coordinating controller" in t for t in texts)
    assert "coordinating controller:" in leg.get_title().get_text()  # what "coord" means
    assert not any("+coord" in t for t in texts)
    assert_readable(fig)


def test_gif_cached_status_pixels_equal_a_fresh_drawing(start_frame):
    raw, r = start_frame
    first = r.draw(raw).copy()
    sc = raw.scenario
    q6 = sc.regions[sc.region_index("q6")].polytope.centroid
    copies = raw.render_copies
    raw.render_copies = np.repeat(np.stack([q6, raw.x[1]])[None], 5, axis=0)
    changed = r.draw(raw).copy()
    raw.render_copies = copies
    again = r.draw(raw)
    assert not np.array_equal(first, changed)
    np.testing.assert_array_equal(first, again)
