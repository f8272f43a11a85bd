"""Credible copies (``copies="task-safe"``): the copy also obeys the safety the intruder knows.

Definition 5 lets a copy run go anywhere the real agent's observations allow; an intruder who
knows the task discards a copy that violates it.  We assume the intruder knows the task's
*invariants* and support exactly this fragment:

* the task is split into its top-level conjuncts (``&``), and ``G`` is distributed over ``&``
  (``G (a & b) = G a & G b``);
* an **invariant** is a conjunct ``G b`` with ``b`` propositional; ``b`` is brought to
  conjunctive normal form and every clause must speak about **one agent**: either only literals
  ``p_k`` / ``!p_k`` of the same agent ``k``, or the single literal ``!p`` on a bare label (no
  agent in ``p``: the clause ``!p_k`` for every agent).  Such an invariant holds on a global run
  iff it holds on every agent's own run, so a credible copy is a copy of Definition 5 that stays,
  per agent, in the regions satisfying that agent's clauses;
* every other conjunct that is *syntactically safe* (in negation normal form only boolean
  operators, ``X``, ``G``, ``R``, ``W``: e.g. ``G (a -> X b)``, a bare ``a`` at the first step),
  and every invariant clause that couples agents (``G !(p_1 & p_2)``, a bare positive ``p``), is
  **rejected** with :class:`~secmarl.errors.InputError`: it is safety the intruder may know, but
  not one this planner can enforce per agent;
* conjuncts that are not syntactically safe (containing ``F``, ``U`` or ``M``) are liveness for
  this purpose and ignored: no finite observation refutes them.

For the shipped tasks (``... & G !obs``) the fragment is ``G !obs``: a copy never enters an
obstacle.

Examples
--------
>>> safe_regions("G F a_1 & G !obs", [frozenset(), frozenset({"obs"})], 2)
[1, 1]
>>> safe_regions("G (a_1 -> !b_1) & F b_2", [frozenset({"a", "b"}), frozenset({"a"})], 2)
[2, 3]
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

from secmarl.errors import InputError
from secmarl.ltl.labels import split_proposition

__all__ = ["safe_regions", "credible_copy", "COPY_MODES"]

COPY_MODES = ("paper", "task-safe")

_SAFE_OPS = frozenset({"true", "false", "ap", "not", "and", "or", "X", "G", "R", "W"})


_MAX_CLAUSES = 10_000  # a larger CNF (exponential in nested | of &) is outside the fragment


def _conjuncts(f):
    """The conjuncts of ``f`` (``G`` distributed over ``&``), left to right; iterative."""
    from secmarl.ltl.formula import always

    stack = [f]
    while stack:
        g = stack.pop()
        if g.op == "and":
            stack += reversed(g.args)
        elif g.op == "G" and g.args[0].op == "and":
            stack += [always(a) for a in reversed(g.args[0].args)]
        else:
            yield g


def _ops(f) -> set[str]:
    return {g.op for g in f.subformulas()}  # iterative


def _cnf(f) -> list[frozenset[tuple[str, bool]]]:
    """Clauses (sets of ``(ap, positive)`` literals) of a propositional formula in NNF."""
    memo: dict[int, list[frozenset[tuple[str, bool]]]] = {}
    for g in f.subformulas():  # children first: no recursion
        if g.op == "true":
            out = []
        elif g.op == "false":
            out = [frozenset()]
        elif g.op == "ap":
            out = [frozenset({(g.name, True)})]
        elif g.op == "not":
            out = [frozenset({(g.args[0].name, False)})]
        elif g.op in ("and", "or"):
            a, b = (memo[id(x)] for x in g.args)
            if (len(a) + len(b) if g.op == "and" else len(a) * len(b)) > _MAX_CLAUSES:
                raise InputError(
                    f"invariant {str(f)[:60]!r} has more than {_MAX_CLAUSES} clauses",
                    field="copies",
                )
            out = a + b if g.op == "and" else [x | y for x, y in itertools.product(a, b)]
        else:  # pragma: no cover - nnf leaves no other operator
            raise AssertionError(g.op)
        memo[id(g)] = out
    return memo[id(f)]


def _clauses(text: str, n_agents: int) -> list[tuple[int, frozenset[tuple[str, bool]]]]:
    """Per-agent clauses ``(agent index, literals on that agent's labels)`` of the invariants."""
    from secmarl.ltl import parse
    from secmarl.ltl.formula import nnf

    out = []
    for conj in _conjuncts(parse(text) if isinstance(text, str) else text):
        g = nnf(conj)
        if not _ops(g) <= _SAFE_OPS:
            continue  # liveness: ignored
        if g.op != "G" or _ops(g.args[0]) & {"X", "G", "R", "W"}:
            raise InputError(
                f"safety conjunct {str(conj)!r} is outside the supported fragment (invariants"
                " G b with b propositional, one agent per clause)",
                field="copies",
            )
        for clause in _cnf(g.args[0]):
            agents = {split_proposition(name)[1] for name, _ in clause}
            if len(clause) == 1 and agents == {None} and not next(iter(clause))[1]:
                name = next(iter(clause))[0]
                out += [(i, frozenset({(name, False)})) for i in range(n_agents)]
            elif len(agents) == 1 and None not in agents:
                k = agents.pop()
                if not 1 <= k <= n_agents:
                    continue  # about an agent that does not exist: the letter never has it
                lits = frozenset((split_proposition(name)[0], pos) for name, pos in clause)
                out.append((k - 1, lits))
            else:
                raise InputError(
                    f"invariant {str(conj)!r} couples agents (clause over "
                    f"{' | '.join(('' if p else '!') + a for a, p in sorted(clause))}); only"
                    " one-agent clauses are supported for credible copies",
                    field="copies",
                )
    return out


def safe_regions(task, labels: Sequence[frozenset[str]], n_agents: int) -> list[int]:
    """Per agent, the bit mask of the regions (by ``labels``) where its copy may be.

    Raises :class:`InputError` for a safety conjunct outside the fragment (module docstring).
    """
    clauses = _clauses(task, n_agents)
    full = (1 << len(labels)) - 1
    masks = [full] * n_agents
    for i, lits in clauses:
        bad = 0
        for r, lab in enumerate(labels):
            if not any((name in lab) == pos for name, pos in lits):
                bad |= 1 << r
        masks[i] &= ~bad
    return masks


def credible_copy(wts, real: Sequence[Sequence[int]], loop: int, agent: int, mask: int):
    """A copy path of ``agent`` along the real lasso ``real[:loop] real[loop:]^omega`` with the
    same shape (closing on ``real[loop]``'s copy after one lap) that stays in ``mask``; None if
    there is none."""
    w = wts[agent]
    n = len(real)

    def allowed(j: int) -> list[int]:
        r = real[j][agent]
        return [
            c
            for c in range(w.n_states)
            if (mask >> c) & 1
            and w.observations[c] == w.observations[r]
            and not (w.secret[c] and w.secret[r])
        ]

    ok = [set(allowed(j)) for j in range(n)]
    fwd = [ok[0] & set(w.initial)]
    for j in range(1, n):
        fwd.append({t for c in fwd[-1] for t, _ in w.successors(c)} & ok[j])
    for c_star in sorted(fwd[loop]):
        sets = {loop: {c_star}}
        for j in range(loop + 1, n):
            sets[j] = {t for c in sets[j - 1] for t, _ in w.successors(c)} & ok[j]
        if not any(w.has_transition(c, c_star) for c in sets[n - 1]):
            continue
        path = [0] * n
        nxt = c_star
        for j in range(n - 1, loop - 1, -1):  # back along the lap from c_star
            nxt = path[j] = next(c for c in sorted(sets[j]) if w.has_transition(c, nxt))
            if j == loop:
                break
        path[loop] = c_star
        for j in range(loop - 1, -1, -1):
            path[j] = next(c for c in sorted(fwd[j]) if w.has_transition(c, path[j + 1]))
        return path
    return None
