"""``episode.gif`` and the environment's renderer: size, legend, status box outside the map."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from secmarl.envs import secure_drones_v0
from secmarl.envs.render import Renderer
from secmarl.scenario import load_scenario


@pytest.fixture
def rendered():
    env = secure_drones_v0.parallel_env(scenario="two_drones", render_mode="rgb_array")
    env.reset(seed=0)
    raw = env.unwrapped
    raw.render_copies = np.repeat(raw.x[None], 5, axis=0)
    img = env.render()
    yield raw, img
    env.close()


def test_frame_is_wide_with_a_legend_and_the_status_box_beside_the_map(rendered):
    raw, img = rendered
    assert img.shape == (460, 1160, 3) and img.dtype == np.uint8
    r = Renderer(raw)
    legend = [t.get_text() for t in r._side.get_legend().get_texts()]
    for a in raw.possible_agents:
        assert f"{a} (real)" in legend and f"{a} copy" in legend
    assert "observation y1" in legend and "obstacle (obs)" in legend
    r.draw(raw)
    renderer = r.fig.canvas.get_renderer()
    box = r._text.get_window_extent(renderer)
    legend_box = r._side.get_legend().get_window_extent(renderer)
    assert box.x0 > r.ax.get_window_extent(renderer).x1  # outside the map
    assert box.y1 <= legend_box.y0  # under the legend, not over it
    assert r.status.startswith("t =   0.0 s")
    assert r._clock.get_window_extent(renderer).y1 <= legend_box.y0
    from matplotlib.colors import to_hex

    from secmarl.plots import style

    for i, dot in enumerate(r._dots):  # the same drone colours as every other figure
        assert to_hex(dot.get_color()) == to_hex(style.agent_colour(i))


def test_demo_gif_starts_at_t0_and_is_smooth(tmp_path, monkeypatch):
    import secmarl.cli.demo as demo

    times = []
    status = Renderer._status

    def spy(env, *args):
        times.append(float(env.t))
        return status(env, *args)

    monkeypatch.setattr(Renderer, "_status", staticmethod(spy))
    result = demo.run_demo(
        out=tmp_path, frames=30, png=False, progress=False, report=lambda s: None
    )
    with Image.open(result.files["gif"]) as gif:
        assert gif.size[0] >= 1000
        n = gif.n_frames
    assert n == len(times) and times[0] == 0.0
    c = load_scenario("two_drones").control
    dt = c.horizon / c.steps
    assert times[-1] == pytest.approx(result.steps * dt)  # ... to the last sample
    every = -(-result.steps // 30)
    assert np.diff(times).max() <= every * dt + 1e-9  # evenly spread, no jumps
    expected = result.steps // every + (1 if result.steps % every else 0)  # + the last sample
    assert n - 1 == expected <= 30
