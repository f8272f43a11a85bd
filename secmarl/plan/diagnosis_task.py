"""Why the task has no run even without security, in the task's words (issue 24).

Three readings, tried in this order; the first that holds is the diagnosis:

1. **Unsatisfiable on its own**: no infinite word satisfies the formula under the meaning of the
   multi-agent propositions (:mod:`secmarl.ltl.labels`: a bare ``label`` holds exactly when some
   ``label_k`` does, for the scenario's ``M`` agents), whatever the workspace.  Checked on the
   task's Büchi automaton restricted to such *consistent* letters; when the formula is a
   conjunction, a minimal set of conjuncts that already conflict is named (deletion-based core,
   for at most :data:`CORE_LIMIT` conjuncts).
2. **Unsatisfiable in this workspace**: the formula needs letters that no placement of the agents
   in regions they can reach from their initial regions produces (ignoring how they move): the
   propositions no agent can make true are named, with the agents' initial regions.
3. **No run from the initial regions**: the words exist and each letter can be produced, but no run
   of the global system ``T_g`` (the agents moving together, one transition per step) is one of
   them; the explicit product analysis says which Büchi states are never reached and whether an
   accepting state is reachable but on no cycle.

Examples
--------
>>> from secmarl.ltl import translate
>>> _consistent_cube_exists(translate("F scan_1 & G !scan"), 2)
False
>>> _consistent_cube_exists(translate("F scan_1 & G !scan_2"), 2)
True
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import networkx as nx

from secmarl.abstraction.wts import WTS
from secmarl.errors import SecmarlError
from secmarl.ltl.automaton import BuchiAutomaton, Cube
from secmarl.ltl.labels import global_letter, split_proposition

__all__ = ["task_reading", "CORE_LIMIT"]

CORE_LIMIT = 12
"""Conjuncts at most for which a minimal conflicting subset is searched (one translation each)."""
_PLACEMENT_LIMIT = 100_000  # placements of the agents enumerated at most for reading 2
_CORE_STATES = 2_000  # state budget of each translation during the core search


def _cube_consistent(cube: Cube, n_agents: int) -> bool:
    """Whether some consistent letter (a bare label iff one of its ``label_k``) satisfies it."""
    labels: dict[str, dict[str, set]] = {}
    for lit, positive in [(p, True) for p in cube.pos] + [(n, False) for n in cube.neg]:
        label, k = split_proposition(lit)
        entry = labels.setdefault(label, {"pos": set(), "neg": set(), "bare": set()})
        if k is None:
            entry["bare"].add(positive)
        elif positive and not 1 <= k <= n_agents:
            return False  # label_k of an agent the scenario does not have is never true
        elif 1 <= k <= n_agents:
            entry["pos" if positive else "neg"].add(k)
    for entry in labels.values():
        if entry["pos"] & entry["neg"] or entry["bare"] == {True, False}:
            return False
        if False in entry["bare"] and entry["pos"]:
            return False
        if True in entry["bare"] and not entry["pos"] and len(entry["neg"]) >= n_agents:
            return False
    return True


def _language_empty(automaton: BuchiAutomaton, edge_ok: Callable) -> bool:
    """No accepting cycle reachable from an initial state over the edges with ``edge_ok``."""
    g = nx.DiGraph()
    g.add_nodes_from(range(automaton.n_states))
    g.add_edges_from((e.source, e.target) for e in automaton.edges if edge_ok(e))
    live: set[int] = set()
    for comp in nx.strongly_connected_components(g):
        v = next(iter(comp))
        if comp & set(automaton.accepting) and (len(comp) > 1 or g.has_edge(v, v)):
            live |= comp
    reach = set(automaton.initial)
    for s0 in automaton.initial:
        reach |= nx.descendants(g, s0)
    return not (reach & live)


def _consistent_cube_exists(automaton: BuchiAutomaton, n_agents: int) -> bool:
    """Whether the automaton accepts some word of consistent letters."""
    return not _language_empty(
        automaton, lambda e: any(_cube_consistent(c, n_agents) for c in e.guard.cubes)
    )


def _conjuncts(formula) -> list:
    out, todo = [], [formula]
    while todo:
        f = todo.pop()
        if f.op == "and":
            todo.extend(reversed(f.args))
        else:
            out.append(f)
    return out


def _core(text: str, n_agents: int) -> list[str] | None:
    """A minimal set of top-level conjuncts that is already unsatisfiable, or None."""
    from secmarl.ltl import parse
    from secmarl.ltl.backends import BuiltinBackend
    from secmarl.ltl.formula import conjunction

    try:
        parts = _conjuncts(parse(text))
        if not 2 <= len(parts) <= CORE_LIMIT:
            return None
        backend = BuiltinBackend()

        def unsat(subset: list) -> bool:
            aut = backend.translate(conjunction(subset), max_states=_CORE_STATES)
            return not _consistent_cube_exists(aut, n_agents)

        core = list(parts)
        for part in parts:
            rest = [p for p in core if p is not part]
            if rest and unsat(rest):
                core = rest
    except (SecmarlError, RecursionError):
        return None
    return [str(p) for p in core]


def _reachable(w: WTS) -> set[int]:
    seen, todo = set(w.initial), list(w.initial)
    while todo:
        for t, _ in w.successors(todo.pop()):
            if t not in seen:
                seen.add(t)
                todo.append(t)
    return seen


def _workspace_letters(wts: Sequence[WTS], aps: frozenset[str]) -> list[frozenset] | None:
    """The letters of every placement of the agents in regions they can reach, or None (many)."""
    per_agent = []
    for w in wts:
        per_agent.append(sorted({frozenset(w.labels[q]) for q in _reachable(w)}, key=sorted))
    count = 1
    for options in per_agent:
        count *= len(options)
        if count > _PLACEMENT_LIMIT:
            return None
    return list({global_letter(combo, aps) for combo in itertools.product(*per_agent)})


def _never_true(wts: Sequence[WTS], aps: frozenset[str]) -> list[str]:
    out = []
    for ap in sorted(aps):
        label, k = split_proposition(ap)
        agents = range(len(wts)) if k is None else [k - 1] if 0 < k <= len(wts) else []
        if any(label in wts[i].labels[q] for i in agents for q in _reachable(wts[i])):
            continue
        if not agents:
            out.append(f"{ap} is never true: the scenario has no agent {k}")
            continue
        who = "; ".join(
            f"agent {wts[i].agent} (from {', '.join(wts[i].states[q] for q in wts[i].initial)})"
            for i in agents
        )
        out.append(f"{ap} is never true: {who} can reach no region labelled {label!r}")
    return out


def task_reading(
    wts: Sequence[WTS], automaton: BuchiAutomaton, formula_text: str | None
) -> tuple[str, tuple[str, ...]] | None:
    """Reading 1 or 2 of the module docstring as ``(head, details)``; None for reading 3."""
    n = len(wts)
    if not _consistent_cube_exists(automaton, n):
        core = _core(formula_text, n) if formula_text else None
        head = "the task is unsatisfiable on its own (whatever the workspace)"
        if core:
            head += ": " + " and ".join(core) + (" conflict" if len(core) > 1 else " is false")
        why = (
            "no infinite word satisfies it, reading each bare proposition (such as scan) as "
            f"'one of its agent forms holds' (scan_1 | ... | scan_{n})"
        )
        return head, (why,)
    letters = _workspace_letters(wts, automaton.aps)
    never = _never_true(wts, automaton.aps)
    if letters is not None:
        producible = set(letters)
        if _language_empty(automaton, lambda e: any(e.guard.holds(lt) for lt in producible)):
            head = "the task is unsatisfiable in this workspace"
            if never:
                head += ": " + never[0]
            detail = (
                "no word the task accepts is made of letters that the agents produce in regions "
                "they can reach from their initial regions"
            )
            return head, (detail, *never)
    return None
