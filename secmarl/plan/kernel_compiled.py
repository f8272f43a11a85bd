"""The compiled search kernel (``secmarl.plan._kernel``, C++) behind the fast planner.

:func:`search` runs the same prefix A* and cycle searches as
:func:`secmarl.plan.kernel_python.search_python`, the reference kernel, node for node: the same
nodes,
bounds, pruning rules and tie-break (``f``, then insertion order), so both return the same plan
and the same counters.  What differs is the representation: a node is packed into a few machine
words (level and automaton state, the real state's code, the agents' copy masks, ``64 // p`` to a
word; in a cycle search the copy relations are interned per agent and packed as 32-bit ids), and
distances, parents and the settled/dominance lists are flat arrays indexed by a node id found
through an open-addressing table; all cycle searches share one table and one heap, cleared
between searches.  The model's tables (moves, copy masks, observations, label classes, the A*
bounds) are handed over once; letters, automaton successors, acceptance and the per-state cycle
bound stay in Python and are called once per distinct argument.

The kernel is built by ``pip install`` from ``secmarl/plan/_kernel.cpp`` (``setup.py``).  Without a
C++ compiler the install skips it and the planner falls back to the Python kernel;
:data:`AVAILABLE` tells which.
"""

from __future__ import annotations

import math
import warnings

from secmarl.plan.kernel_python import _Found
from secmarl.plan.product_model import _Model
from secmarl.util.budget import current as current_budget

_ABI = 2  # the interface of secmarl/plan/_kernel.cpp this module speaks (its ABI constant)

try:
    from secmarl.plan import _kernel
except ImportError:  # built without a compiler: the Python kernel is used
    _kernel = None
    _MISSING = "secmarl.plan._kernel is not built (no C++ compiler at install time)"
else:
    _MISSING = None
    if getattr(_kernel, "ABI", None) != _ABI:  # an .so left from an older _kernel.cpp
        _MISSING = (
            "secmarl.plan._kernel was built from an older secmarl/plan/_kernel.cpp; "
            "run `pip install -e .` again to rebuild it"
        )
        warnings.warn(f"{_MISSING} (the Python kernel is used meanwhile)", stacklevel=2)
        _kernel = None

__all__ = ["AVAILABLE", "search", "unsupported"]

AVAILABLE: bool = _kernel is not None
"""Whether the compiled kernel was built with this installation."""

_WORDS = 80  # node key words the kernel's buffers hold


def unsupported(model: _Model) -> str | None:
    """Why the compiled kernel cannot search ``model`` (None: it can)."""
    if _kernel is None:
        return _MISSING
    if type(model) is not _Model:
        return f"{type(model).__name__} (crossing 'any-order') is searched in Python"
    M, p = model.M, model.p
    if p > 64:
        return f"{p} regions per agent: copy masks above 64 bits"
    if p**M >= 2**63:
        return f"{p}^{M} global states: codes above 63 bits"
    if 2 + max(math.ceil(M / (64 // p)), math.ceil(M / 2)) > _WORDS:
        return f"{M} agents: node keys above {_WORDS} words"
    if model.aut.n_states >= 2**55:
        return "automaton states above 55 bits"
    if math.prod(len(c) for c in model.class_labels) >= 2**63:
        return "too many label classes"
    parts = getattr(model.aut, "parts", ())
    if len(parts) > 64:
        return f"{len(parts)} task classes (at most 64)"
    return None


def _bound_tables(model: _Model) -> tuple:
    aut = model.aut
    if model.part_tables:
        return (
            True,
            list(aut.radix),
            [a.n_states for a in aut.parts],
            list(model.part_tables),
        )
    return (False, [1], [aut.n_states], [(model.V, model.U)])


def _spec(model: _Model, init: list[tuple], beta: float) -> dict:
    radix, r = [], 1
    for classes in reversed(model.class_labels):
        radix.append(r)
        r *= len(classes)
    guard = current_budget()
    return {
        "M": model.M,
        "p": model.p,
        "type_a": model.type_a,
        "type_b": model.type_b,
        "beta": float(beta),
        "stop_lb": float(model.stop_lb),
        "stride": model.stride,
        "succ": [[[x for move in row for x in move] for row in agent] for agent in model.succ],
        "allowed": model.allowed,
        "csucc": model.csucc,
        "obs": model.obs,
        "secret": [[int(bool(x)) for x in w.secret] for w in model.wts],
        "label_class": model.label_class,
        "class_radix": list(reversed(radix)),
        "dist": model.dist,
        "bound": _bound_tables(model),
        "init": [(s, code, copies) for _, s, code, copies in init],
        "letter": model.letter_id,
        "delta": model.delta,
        "accepting": lambda s: s in model.accepting,
        "cycle_lower": lambda s, code: model.cycle_lower(s, model.real_of(code)),
        "cycle_tables": lambda s, code: model.cycle_tables(s, model.real_of(code)),
        "n_states": model.aut.n_states,
        "guard": guard,
        "max_states": None if guard is None else guard.max_states,
    }


def search(model: _Model, init: list[tuple], beta: float) -> _Found:
    """The fast planner's search in the compiled kernel (``init``: level-0 nodes)."""
    (best, g, prefix, c_cost, cycle, copy, nodes, states, edges, searches, seen) = _kernel.search(
        _spec(model, init, beta)
    )
    model.edges = edges
    if prefix is None:
        return _Found(
            math.inf, 0.0, [], 0.0, [], None, nodes, states, edges, searches, seen, "compiled"
        )
    return _Found(
        cost=best,
        prefix_cost=g,
        prefix_codes=[code for _, code in prefix],
        suffix_cost=c_cost,
        cycle_codes=list(cycle),
        copy=copy,
        nodes=nodes,
        states=states,
        edges=edges,
        cycle_searches=searches,
        accepting_seen=seen,
        kernel="compiled",
    )
