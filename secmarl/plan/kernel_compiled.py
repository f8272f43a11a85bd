"""The compiled search kernel (``secmarl.plan._kernel``, C++) behind the fast planner.

:func:`search` runs the same prefix A* and cycle searches as
:func:`secmarl.plan.kernel_python.search_python`, the reference kernel, node for node: the same
nodes,
bounds, pruning rules and tie-break (``f``, then insertion order), so both return the same plan
and the same counters.  What differs is the representation: the search works on a node packed
into a few machine words (level and automaton state, the real state's code, the agents' copy
masks, ``64 // p`` to a word; in a cycle search the copy relations interned per agent as
32-bit ids), and stores it packed bit by bit (the masks as sub-masks of the copies the agent's
region admits, the relation ids in 8 bits, widened when a search needs more) in block arrays
behind an open-addressing table whose slots hold a 32-bit fingerprint beside the node id;
distances, parents and the settled/dominance lists are block arrays indexed by that id
(issue 25: ``kernel/store.hpp``, ``kernel/codec.hpp``; :data:`last_memory` reports the bytes).
The model's tables (moves, copy masks, observations, label classes, the A* bounds) are
handed over once, and so is the task automaton: a :class:`~secmarl.ltl.BuchiAutomaton` or a
:class:`~secmarl.plan.task_automaton.ProductAutomaton` of them is compiled to cubes over bit
sets of propositions (:func:`_automaton_spec`, ``kernel/automaton.hpp``), so letters,
successors and acceptance are evaluated in C++; other automata are called back in Python once
per distinct argument.  The cycle searches' bound tables are fetched once per agent and target
(:meth:`~secmarl.plan.product_model._Model.cycle_table`; for a per-agent product automaton the
layered and synchronous tables of
:meth:`~secmarl.plan.task_automaton.ProductAutomaton.cycle_tables`, the prefix search's those
of :meth:`~secmarl.plan.task_automaton.ProductAutomaton.terminal_bound` handed over at once),
and the cycle bound of a monolithic automaton is evaluated from its tables.

The kernel is built by ``pip install`` from ``secmarl/plan/_kernel.cpp`` (``setup.py``).  Without a
C++ compiler the install skips it and the planner falls back to the Python kernel;
:data:`AVAILABLE` tells which.
"""

from __future__ import annotations

import math
import warnings

from secmarl.ltl import BuchiAutomaton
from secmarl.ltl.labels import global_letter
from secmarl.plan.kernel_python import _Found, product_cycle_tables
from secmarl.plan.product_model import _Model
from secmarl.plan.task_automaton import ProductAutomaton
from secmarl.util.budget import current as current_budget

_ABI = 5  # the interface of secmarl/plan/_kernel.cpp this module speaks (its ABI constant)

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

_RELATION_ID_BITS = 8  # the cycle searches' first width of a copy relation's id (tests: 1)
_DENSE_WALKS = 4_000_000  # most closed-walk values handed over densely (else: called back)

last_memory: dict[str, int] | None = None
"""The last search's own memory in bytes at its peak, by structure (``node_table``: packed keys
and hash slots; ``node_arrays``: distance, parent, tick, settled flag, dominance link;
``heap``; ``dominance``; ``cycle_search``: its largest search; ``caches``), with ``nodes``,
``key_bytes`` (the packed key's size) and ``relation_id_bits`` (the cycle searches' width of a
copy relation's id, widened from 8 as needed): a diagnostic for benchmarks and tests
(docs/performance.md), None before any search."""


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
    """The prefix search's bound for the kernel: ``(product, radix, n_states per class, [(V,
    U) per class], layered, sync)``; ``layered``: the per-agent product's tables with terminal
    costs (:meth:`~secmarl.plan.task_automaton.ProductAutomaton.terminal_bound`, set by
    :func:`secmarl.plan.astar.solve_fast`: ``V[i][layer][s][r]``) and ``sync`` its
    synchronous part ``(horizon, class per agent, E per agent, U per agent)``, else the
    classes' distances to acceptance (``V[i][s][r]``) or the monolithic tables (sync None)."""
    aut = model.aut
    layered = getattr(model, "layered_tables", None)
    if layered is not None:
        sync = model.sync_tables
        return (
            True,
            list(aut.radix),
            [a.n_states for a in aut.parts],
            list(layered),
            True,
            sync,
        )
    if model.part_tables:
        return (
            True,
            list(aut.radix),
            [a.n_states for a in aut.parts],
            list(model.part_tables),
            False,
            None,
        )
    return (False, [1], [aut.n_states], [(model.V, model.U)], False, None)


def _terms(model: _Model) -> list[tuple]:
    """The bound's terms (``model.terms``) for the kernel: ``(a, -1, None, None)`` for agent
    ``a`` alone (its rows of the ``bound`` tables), ``(a, b, G, GW)`` for a coupled pair
    (:meth:`~secmarl.plan.product_model._Model._group_bounds`): ``G`` its three phase tables
    concatenated, ``GW`` its closed walks or None.  Empty without pairs (the per-agent sum)."""
    if not model.pairs:
        return []
    out = []
    for term in model.terms:
        if len(term) == 1:
            out.append((term[0], -1, None, None))
        else:
            g = model.group[term]
            out.append((term[0], term[1], g[0] + g[1] + g[2], model.group_walks.get(term)))
    return out


def _words(bits: int, aw: int) -> list[int]:
    return [(bits >> (64 * w)) & 0xFFFFFFFFFFFFFFFF for w in range(aw)]


def _nba_tables(aut: BuchiAutomaton, index: dict[str, int], aw: int) -> tuple:
    """One Büchi automaton as the kernel's tables (``kernel/automaton.hpp``): per state its
    out-edges (non-false guards, in ``out_edges`` order), per edge its target and cubes, per
    cube the bit sets of its positive and negative propositions."""
    out_off, target, cube_off, pos, neg = [0], [], [0], [], []
    for s in range(aut.n_states):
        for guard, t in aut.out_edges(s):
            target.append(t)
            for c in guard.cubes:
                pos += _words(sum(1 << index[a] for a in c.pos), aw)
                neg += _words(sum(1 << index[a] for a in c.neg), aw)
            cube_off.append(len(pos) // aw)
        out_off.append(len(target))
    acc = [int(s in aut.accepting) for s in range(aut.n_states)]
    return (aut.n_states, acc, out_off, target, cube_off, pos, neg)


def _automaton_spec(model: _Model) -> tuple[tuple, int, list] | None:
    """The task automaton compiled for the kernel: ``((product, radix, aw, parts), n_classes,
    ap_bits)``, or None when it is neither a :class:`~secmarl.ltl.BuchiAutomaton` nor a
    :class:`~secmarl.plan.task_automaton.ProductAutomaton` of them (the kernel then calls
    ``model.delta`` and the acceptance test back).  ``ap_bits[i][c]``: the propositions
    agent ``i`` makes true in label class ``c`` (:func:`~secmarl.ltl.labels.global_letter`
    of that agent alone), so a letter is the union of the agents' bit sets."""
    aut = model.aut
    if type(aut) is BuchiAutomaton:
        product, radix, parts = False, [1], [aut]
    elif type(aut) is ProductAutomaton and all(type(a) is BuchiAutomaton for a in aut.parts):
        product, radix, parts = True, list(aut.radix), list(aut.parts)
    else:
        return None
    names = sorted(model.aps)
    index = {a: k for k, a in enumerate(names)}
    aw = max(1, math.ceil(len(names) / 64))
    n_classes = max(len(c) for c in model.class_labels)
    ap_bits = []
    for i, classes in enumerate(model.class_labels):
        row = []
        for c in range(n_classes):
            if c < len(classes):
                true = global_letter([frozenset()] * i + [classes[c]], model.aps)
                row.append(_words(sum(1 << index[a] for a in true), aw))
            else:
                row.append([0] * aw)
        ap_bits.append(row)
    tables = [_nba_tables(a, index, aw) for a in parts]
    return (product, radix, aw, tables), n_classes, ap_bits


def _cycle_lower_spec(model: _Model):
    """``model.cycle_lower`` for the kernel: its tables ``(min_cycle, walks or None)`` when the
    kernel can evaluate it (a monolithic automaton, at most :data:`_DENSE_WALKS` values:
    ``walks[i][s * p + r]`` dense, inf off the accepting states), else the method itself
    (called once per distinct node)."""
    size = model.aut.n_states * model.p
    if model._cycle_bound is not None or size * model.M > _DENSE_WALKS:
        return lambda s, code: model.cycle_lower(s, model.real_of(code))
    walks = None
    if all(c is not None for c in model.walks):
        walks = [[c.get(x, math.inf) for x in range(size)] for c in model.walks]
    return (model.min_cycle, walks)


def _spec(model: _Model, init: list[tuple], beta: float) -> dict:
    radix, r = [], 1
    for classes in reversed(model.class_labels):
        radix.append(r)
        r *= len(classes)
    guard = current_budget()
    compiled = _automaton_spec(model)
    layered = product_cycle_tables(model)
    bound = _bound_tables(model)
    product = bound[0]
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
        "bound": bound,
        "terms": _terms(model),
        "init": [(s, code, copies) for _, s, code, copies in init],
        "letter": model.letter_id,
        "delta": model.delta,
        "accepting": lambda s: s in model.accepting,
        "automaton": None if compiled is None else compiled[0],
        "n_classes": 0 if compiled is None else compiled[1],
        "ap_bits": [] if compiled is None else compiled[2],
        "cycle_lower": _cycle_lower_spec(model),
        "cycle_table": model.cycle_table if model.has_cycle_tables else None,
        "layered_table": None if layered is None or not product else layered,
        "layered_sync": None
        if layered is None or not product
        else (layered.horizon, layered.classes, layered.sync),
        "relation_id_bits": _RELATION_ID_BITS,
        "n_states": model.aut.n_states,
        "guard": guard,
        "max_states": None if guard is None else guard.max_states,
    }


def search(model: _Model, init: list[tuple], beta: float) -> _Found:
    """The fast planner's search in the compiled kernel (``init``: level-0 nodes)."""
    global last_memory
    (best, g, prefix, c_cost, cycle, copy, nodes, states, edges, searches, seen, memory) = (
        _kernel.search(_spec(model, init, beta))
    )
    last_memory = memory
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
