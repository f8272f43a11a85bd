"""The compiled search kernel (secmarl.plan._kernel) against the Python reference kernel.

Both kernels run the same search node for node (:mod:`secmarl.plan.kernel_compiled`), so on every
instance they must return the same plan (prefix, suffix, copies), the same costs and the same
counters (nodes, states, edges, cycle searches), or fail at the same stage; under a state budget
both must stop with the same message.  Instances: the random small ones of
``test_plan_random`` and ``test_plan_conjuncts`` (monolithic and per-agent automata, every
security kind), and larger random ones that exercise the packing of copy masks (more than 32
regions: one mask per word; 17-32: two; an odd number of agents for the copy relations).
The oracles behind the optimum itself (Algorithm 1 as written, brute force) are in those test
files, which run with the default kernel (compiled where built).
"""

from __future__ import annotations

import dataclasses
import os
import random

import pytest
from test_plan_conjuncts import _conjunction
from test_plan_oracle import random_wts
from test_plan_random import SECURITY, _instance

from secmarl.errors import BudgetExceededError, InputError
from secmarl.ltl import translate
from secmarl.plan import kernel_compiled as _compiled
from secmarl.plan import plan
from secmarl.plan.astar import solve_fast
from secmarl.plan.product_model import _Model
from secmarl.plan.task_automaton import task_automaton
from secmarl.util.budget import Budget, budget_scope

# CI builds the kernel; a machine without a C++ compiler may opt out of this module.
if os.environ.get("SECMARL_NO_KERNEL") and not _compiled.AVAILABLE:
    pytest.skip("SECMARL_NO_KERNEL is set and the kernel is not built", allow_module_level=True)


def test_kernel_is_built():
    assert _compiled.AVAILABLE, "secmarl.plan._kernel was not built by pip install (C++ compiler?)"


def _both(wts, aut, security, beta, **kw):
    out = []
    for kernel in ("python", "compiled"):
        try:
            out.append(solve_fast(wts, aut, security, beta, kernel=kernel, **kw))
        except BudgetExceededError as err:
            out.append(("budget", str(err)))
    return out


def _same(py, cc) -> None:
    if isinstance(py, tuple) or isinstance(cc, tuple):
        assert py == cc
        return
    for field in ("prefix", "suffix", "prefix_cost", "suffix_cost", "cost"):
        assert getattr(py, field) == getattr(cc, field), field
    for field in ("nodes", "states", "edges", "cycle_searches"):
        assert getattr(py, field) == getattr(cc, field), field


def _supported(wts, aut, security) -> bool:
    model = _Model(wts, aut, security in ("A", "AB"), security in ("B", "AB"))
    return _compiled.unsupported(model) is None


@pytest.mark.parametrize("seed", range(120))
def test_random_small_instances_same_plan(seed):
    wts, formula, security, beta = _instance(seed)
    aut = translate(formula)
    assert _supported(wts, aut, security)
    _same(*_both(wts, aut, security, beta))


@pytest.mark.parametrize("seed", range(60))
def test_per_agent_automata_same_plan(seed):
    rng = random.Random(7000 + seed)
    agents = rng.choice([2, 3])
    wts = random_wts(rng, agents, rng.randint(3, 5))
    aut = task_automaton(_conjunction(rng, agents), split=True)
    security = SECURITY[seed % 4]
    _same(*_both(wts, aut, security, rng.choice([0.0, 0.5, 1.0])))


@pytest.mark.parametrize("seed", range(24))
def test_larger_instances_same_plan(seed):
    """Wider packing: 17-40 regions, 2-5 agents; a state budget keeps the Python side short."""
    rng = random.Random(9100 + seed)
    regions = rng.choice([17, 24, 33, 40])
    agents = rng.choice([2, 3]) if regions > 24 else rng.choice([3, 5])
    wts = [
        dataclasses.replace(  # few secrets, two observations: Type-A has initial copies
            w,
            secret=tuple(rng.random() < 0.1 for _ in range(regions)),
            observations=tuple(f"y{r % 2}" for r in range(regions)),
            initial=tuple(sorted(rng.sample(range(regions), 3))),
        )
        for w in random_wts(rng, agents, regions, density=2.5 / regions)
    ]
    formula = " & ".join(f"G F a_{k}" for k in range(1, agents + 1))
    if seed % 2:
        formula = f"({formula}) & G !b"
    aut = task_automaton(formula, split=bool(seed % 3 == 0))
    security = ("A", "AB", "B", "AB")[seed % 4]
    with budget_scope(Budget(max_states=60_000)):
        py, cc = _both(wts, aut, security, 0.5)
    _same(py, cc)


def test_budget_stops_both_kernels_alike():
    """Every state budget stops both kernels at the same stage and size (prefix and suffix)."""
    rng = random.Random(5)
    wts = random_wts(rng, 3, 5)
    aut = translate("G F a_1 & G F b_2 & G F a_3")
    stages = set()
    for limit in range(1, 100, 3):
        with budget_scope(Budget(max_states=limit)):
            py, cc = _both(wts, aut, "A", 0.5)
        _same(py, cc)
        if isinstance(py, tuple) and py[0] == "budget":
            stages.add(py[1].split(":")[1].strip())
    assert stages == {"prefix search", "suffix search"}


def test_plan_kernels_agree_on_the_case_study():
    a = plan("two_drones", kernel="python")
    b = plan("two_drones", kernel="compiled")
    assert a.cost == b.cost and a.prefix == b.prefix and a.suffix == b.suffix


def test_bad_kernel_name_is_an_input_error():
    with pytest.raises(InputError, match="kernel"):
        plan("two_drones", kernel="numba")


def test_a_stale_build_is_not_used(monkeypatch):
    """An .so built from an older _kernel.cpp (another ABI) falls back to Python, with a warning
    that says how to rebuild; ``kernel="compiled"`` is then an input error naming it."""
    import importlib
    import sys
    import types

    import secmarl.plan

    stale = types.ModuleType("secmarl.plan._kernel")  # no ABI constant: an older build
    monkeypatch.setitem(sys.modules, "secmarl.plan._kernel", stale)
    monkeypatch.setattr(secmarl.plan, "_kernel", stale, raising=False)
    try:
        with pytest.warns(UserWarning, match="pip install -e"):
            mod = importlib.reload(_compiled)
        assert not mod.AVAILABLE and "older" in mod._MISSING
        with pytest.raises(InputError, match="older"):
            plan("two_drones", kernel="compiled")
        assert plan("two_drones", kernel="auto").stats.kernel == "python"
    finally:
        monkeypatch.undo()
        importlib.reload(_compiled)
    assert _compiled.AVAILABLE
