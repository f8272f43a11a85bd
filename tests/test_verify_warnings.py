"""verify warns (stderr, verdict ``warnings``) on ``--semantics finite`` with a lasso log and on
``t`` steps that disagree with ``dt``; the verdict itself is unchanged."""

from __future__ import annotations

import numpy as np

from secmarl.cli import main
from secmarl.verify import verify, write_discrete_rollout, write_rollout


def test_finite_semantics_on_a_lasso_warns(tmp_path, capsys):
    p = tmp_path / "lasso.jsonl"
    write_discrete_rollout(
        p, scenario="example1", agents=["agent1", "agent2"], states=[["E", "C"]], loop=0
    )
    v = verify(p, semantics="finite")
    assert v.semantics == "lasso"
    assert any("semantics 'finite' does not apply" in w for w in v.warnings)
    assert verify(p).warnings == verify(p, semantics="stutter").warnings
    assert not any("finite" in w for w in verify(p).warnings)
    main(["verify", str(p), "--semantics", "finite"])
    err = capsys.readouterr().err
    assert "warning" in err and "does not apply" in err and "lasso" in err


def _continuous(path, t, dt):
    from secmarl.abstraction import build_wts
    from secmarl.plan import plan
    from secmarl.trajectory import plan_trajectory

    sc = "two_drones"
    p = plan(sc, security="none")
    tr = plan_trajectory(p, build_wts(sc))
    n = len(t)
    write_rollout(path, scenario=sc, agents=list(p.agents), dt=dt, t=t, x=tr.x[:n], u=None,
                  loop=None)  # fmt: skip
    return n


def test_t_steps_disagreeing_with_dt_warn(tmp_path):
    from secmarl.scenario import load_scenario

    dt = load_scenario("two_drones").control.dt
    good, bad = tmp_path / "good.jsonl", tmp_path / "bad.jsonl"
    n = 30
    _continuous(good, np.arange(n) * dt, dt)
    _continuous(bad, np.arange(n, dtype=float), dt)  # t = 0, 1, 2 ... with dt = 0.1
    vg, vb = verify(good), verify(bad)
    assert not any("t steps" in w for w in vg.warnings)
    (w,) = [w for w in vb.warnings if "t steps" in w]
    assert f"dt = {dt:g}" in w and "t[1] - t[0] = 1" in w and f"{n - 1} of {n - 1}" in w
    assert "(line 3)" in w  # header on line 1, record 0 on line 2
    assert vg.ltl.verdict == vb.ltl.verdict and vg.path == vb.path
