"""``verify(rollout, scenario)``: LTL acceptance and Type-A/B security of one logged rollout.

The pipeline: read the log (:mod:`.rollout`), resolve its scenario, build the agents' WTSs,
turn the records into a global path (Definition 7, :mod:`.discretize`), close it according to
the semantics, then check the task formula (Büchi automaton product with the lasso, or LTL3 on
a finite path) and Type-A / Type-B security (:mod:`.security`).

Scenario resolution for a header ``"scenario": s`` follows ``docs/formats.md`` only: an absolute
path; else a file ``s`` relative to the log's folder; else a packaged scenario name.  The working
folder is never searched (an in-memory log, which has no folder, is the exception).  The verdict
records the file used and its SHA-256.

Examples
--------
>>> import tempfile, os
>>> p = os.path.join(tempfile.mkdtemp(), "run.jsonl")
>>> write_discrete_rollout(p, scenario="example1", agents=["agent1", "agent2"],
...                        states=[["D", "E"], ["E", "B"]], loop=None)
>>> v = verify(p, security="AB")
>>> v.type_a.verdict, v.type_b.verdict, v.semantics
('secure', 'secure', 'stutter')
"""

from __future__ import annotations

import os
from collections import OrderedDict
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import ArgumentTypeError, InputError, RolloutError, ScenarioError
from secmarl.scenario.model import SECURITY_KINDS  # the kinds of [task] security, named once

from .crossing import type_a_any_order
from .discretize import DiscretePath, apply_semantics, discretize
from .finite import DEFAULT_LAPS, FiniteScores, finite_scores
from .rollout import Rollout, read_rollout, rollout_path
from .rollout_checks import check_rollout
from .security import type_a, type_b, type_b_any_order, unfold_copy
from .verdict import LTLResult, TypeAResult, TypeBResult, Verdict
from .write import write_discrete_rollout  # noqa: F401 (doctest)

__all__ = ["verify", "resolve_scenario", "fold_lasso", "SECURITY_KINDS", "SEMANTICS", "COPIES"]

SEMANTICS = ("stutter", "finite")
CROSSINGS = ("synchronous", "any-order")
COPIES = ("paper", "task-safe")  # as the planner's copies (secmarl.security.credible.COPY_MODES)

_CONTEXTS: OrderedDict[Any, tuple] = OrderedDict()  # scenario -> (scenario, wts, partition)
_SCENARIOS: OrderedDict[tuple, Any] = OrderedDict()  # (resolved path, mtime) -> Scenario


def verify(
    rollout: str | os.PathLike | Rollout,
    scenario: Any = None,
    *,
    security: str | None = None,
    semantics: str = "stutter",
    crossing: str = "synchronous",
    laps: int = DEFAULT_LAPS,
    copies: str = "paper",
) -> Verdict:
    """Verify one rollout against its scenario's task and security requirement.

    Parameters
    ----------
    rollout
        A log file or a parsed :class:`~secmarl.verify.rollout.Rollout`.
    scenario
        A :class:`secmarl.scenario.Scenario`, a scenario path / packaged name, or ``None`` to
        use the log header's ``scenario``.
    security
        ``"none"``, ``"A"``, ``"B"`` or ``"AB"``; default the scenario's ``task.security``.
    semantics
        For finite logs: ``"stutter"`` (the last global state repeats forever, Definition 7's
        convention; the default) or ``"finite"`` (LTL3 verdict, security on the finite path).
        Lasso logs are always checked exactly (``semantics = "lasso"`` in the verdict).
    crossing
        ``"synchronous"`` (default, Definition 7) or ``"any-order"``: agents that switch
        between the same two samples may have crossed in any order, and Type-B must hold on
        every intermediate state and Type-A on every such order, waits included
        (:mod:`~secmarl.verify.crossing`).
        With ``"finite"`` the verdict also carries :attr:`Verdict.finite`
        (:class:`~secmarl.verify.finite.FiniteScores`: verified accepting laps, safety part,
        Type-A/B on the logged path, ``task``), for lasso logs on the logged records alone.
    laps
        The lap threshold ``k`` of ``Verdict.finite.task`` (default 2).
    copies
        Which copies witness Type-A: ``"paper"`` (default, Definition 5: any copy with the
        same observations) or ``"task-safe"``: only *credible* copies, which also keep the
        task's invariants ``G b`` (the notion of ``plan(..., copies="task-safe")``: per agent the
        regions of :func:`secmarl.security.credible.safe_regions`; for the case study the copy
        never enters the obstacle).  A path whose only copies break an invariant is Type-A
        secure under ``paper`` and insecure under ``task-safe``.  A task outside that fragment
        is an :class:`InputError` on ``copies``.

    Returns
    -------
    Verdict

    Raises
    ------
    RolloutError
        A malformed log (a file, or a ``Rollout`` built in memory: checked with the readers'
        rules, :func:`~secmarl.verify.rollout_checks.check_rollout`), a missing scenario, or a
        log that is not a run of the abstraction.
    ScenarioError
        The scenario file itself is malformed.
    ArgumentTypeError
        ``rollout`` is neither a path (``str``, ``os.PathLike``; not ``bytes``) nor a
        ``Rollout``, ``scenario`` is of another type, ``laps`` is not an integer >= 0.
    InputError
        An unknown ``security``, ``semantics``, ``crossing`` or ``copies``; with
        ``copies="task-safe"``, a task whose safety conjuncts are outside the fragment.
    """
    _choice(semantics, SEMANTICS, "semantics")
    _choice(crossing, CROSSINGS, "crossing")
    _choice(copies, COPIES, "copies")
    if security is not None:
        _choice(security, SECURITY_KINDS, "security")
    if isinstance(laps, bool) or not isinstance(laps, int | np.integer) or laps < 0:
        raise ArgumentTypeError(f"must be an integer >= 0, got {laps!r}", field="laps")
    if isinstance(rollout, Rollout):
        ro = check_rollout(rollout)
    else:
        what = "a rollout file path (str or os.PathLike) or a secmarl.verify.Rollout"
        ro = read_rollout(rollout_path(rollout, "rollout", what))
    sc = resolve_scenario(ro, scenario)
    sc, wts, partition = _context(sc)
    kind = sc.task.security if security is None else security
    if kind not in SECURITY_KINDS:
        raise InputError(f"must be one of {SECURITY_KINDS}, got {kind!r}", field="security")
    warnings = list(_agent_warnings(ro, sc)) + _time_warnings(ro)
    path = discretize(ro, sc, wts, partition if ro.kind == "continuous" else None)
    path, used = apply_semantics(path, semantics)
    if semantics == "finite" and used == "lasso":
        warnings.append(
            f"semantics 'finite' does not apply: the log is a lasso (loop = {ro.loop}), "
            "checked exactly as the infinite run prefix (cycle)^omega"
        )
    warnings += path.warnings
    if path.stutter:
        last = path.states[-1]
        for i, w in enumerate(wts):
            if not w.has_transition(int(last[i]), int(last[i])):
                warnings.append(
                    f"agent {sc.agents[i].name!r} remains in region {w.states[last[i]]!r}, which "
                    "has no self-loop in its WTS: the repetition is Definition 7's convention "
                    "(for the copy as well), not a transition"
                )
    names = wts[0].states
    try:
        ltl = _check_ltl(sc, wts, path)
    except RecursionError:  # the LTL parser / translator: bad input in the scenario's task
        raise ScenarioError(
            "the formula is nested too deeply to translate (simplify it)",
            file=None if sc.path is None else str(sc.path),
            field="task.ltl",
        ) from None
    allowed = _copy_masks(sc, wts, copies) if "A" in kind else None
    ta = (
        _type_a(path, wts, sc, names, crossing, allowed)
        if "A" in kind
        else TypeAResult("not_checked")
    )
    tb = _type_b(path, wts, sc, names, crossing) if "B" in kind else TypeBResult("not_checked")
    ok = ltl.verdict == "satisfied" and "insecure" not in (ta.verdict, tb.verdict)
    finite = None
    if semantics == "finite":
        done = (ltl, ta, tb) if used == "finite" else None
        finite = _finite(sc, wts, path, kind, laps, done, allowed)
    return Verdict(
        ok=ok,
        semantics=used,
        path=_named(path.states.tolist(), names),
        loop=path.loop,
        ltl=ltl,
        type_a=ta,
        type_b=tb,
        rollout=ro.file,
        scenario=sc.name,
        warnings=tuple(warnings),
        scenario_file=None if sc.path is None else str(Path(sc.path).resolve()),
        scenario_sha256=_sha256_of(sc),
        crossing=crossing,
        finite=finite,
        copies=copies,
    )


# ----------------------------------------------------------------------------------------------
# scenario resolution and caches


def resolve_scenario(ro: Rollout, scenario: Any = None):
    """The scenario of a rollout: the argument if given, else the header's reference."""
    from secmarl.scenario import Scenario, load_scenario, packaged_path, packaged_scenarios

    if isinstance(scenario, Scenario):
        return scenario
    if scenario is not None:
        what = "a Scenario, a scenario file path (str or os.PathLike) or a packaged name"
        text = rollout_path(scenario, "scenario", what)
        if os.path.exists(text) and not os.path.isfile(text):  # never opened
            raise ScenarioError(f"is {_not_a_file(Path(text))}: refused before reading", file=text)
        return _load_cached(Path(text), load_scenario, name=text)
    ref = ro.scenario
    where = {"file": ro.file, "line": 1 if ro.lines is not None else None, "field": "scenario"}
    if ref is None:
        raise RolloutError(
            'the header names no scenario: add "scenario" to it or pass --scenario', **where
        )
    if os.path.isabs(ref):
        candidate = Path(ref)
    elif ro.path is not None:  # relative: to the log's folder, never to the working folder
        candidate = ro.path.parent / ref
    else:  # an in-memory log has no folder: the working folder stands in for it
        candidate = Path(ref)
    try:
        is_file, exists = candidate.is_file(), candidate.exists()
    except (OSError, ValueError) as err:  # a name too long for the file system, a NUL byte
        shown = ref if len(ref) <= 80 else ref[:60] + f"... ({len(ref)} characters)"
        why = getattr(err, "strerror", None) or str(err)
        raise RolloutError(f"scenario {shown!r} cannot be a file name ({why})", **where) from None
    if is_file:
        return _load_cached(candidate, load_scenario)
    if exists:  # a folder, a FIFO, a device: never opened
        raise RolloutError(
            f"scenario {ref!r} is {_not_a_file(candidate)}: refused before reading", **where
        )
    if os.path.isabs(ref) or "/" in ref or os.sep in ref:
        raise RolloutError(f"scenario file {ref!r} not found", **where)
    packaged = packaged_path(ref)
    if packaged is None:
        known = ", ".join(packaged_scenarios())
        raise RolloutError(
            f"scenario {ref!r} is neither a file next to the log nor a packaged scenario "
            f"(packaged: {known})",
            **where,
        )
    return _load_cached(packaged, load_scenario)


def _not_a_file(path: Path) -> str:
    return "a folder" if path.is_dir() else "not a regular file (a FIFO, device or socket)"


def _choice(value: Any, allowed: tuple[str, ...], field: str) -> None:
    if not isinstance(value, str):
        raise ArgumentTypeError(
            f"must be one of {', '.join(allowed)}, got {type(value).__name__}", field=field
        )
    if value not in allowed:
        raise InputError(f"must be one of {', '.join(allowed)}, got {value!r}", field=field)


def _sha256_of(sc) -> str | None:
    """The SHA-256 of the bytes ``sc`` was loaded from (``None``: built in memory)."""
    digest = getattr(sc, "sha256", None)
    if digest is not None or sc.path is None:
        return digest
    import hashlib

    try:
        return hashlib.sha256(Path(sc.path).read_bytes()).hexdigest()
    except OSError:
        return None


def _load_cached(path: Path | None, load, name: str | None = None):
    key: tuple
    if path is not None and path.is_file():
        st = path.stat()
        key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
        source: Any = path
    else:
        key = ("name", name)
        source = name
    sc = _SCENARIOS.get(key)
    if sc is None:
        sc = load(source)
        _SCENARIOS[key] = sc
        while len(_SCENARIOS) > 16:
            _SCENARIOS.popitem(last=False)
    return sc


def _context(sc):
    """``(scenario, wts, partition)``, cached per scenario object."""
    from secmarl.abstraction import build_wts

    hit = _CONTEXTS.get(id(sc))
    if hit is not None and hit[0] is sc:
        return hit
    wts = build_wts(sc)
    partition = None
    if sc.workspace is not None:
        from secmarl.geometry import partition_of

        partition = partition_of(sc)
    ctx = (sc, wts, partition)
    _CONTEXTS[id(sc)] = ctx
    while len(_CONTEXTS) > 16:
        _CONTEXTS.popitem(last=False)
    return ctx


def _named(rows: list[list[int]], names: tuple[str, ...]) -> tuple[tuple[str, ...], ...]:
    lookup = np.array(names, dtype=object)
    return tuple(map(tuple, lookup[np.asarray(rows, dtype=np.int64)].tolist()))


def _unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique rows of a small-integer ``(N, M)`` array and the inverse index, fast."""
    a = np.asarray(a, dtype=np.int64)
    base = int(a.max()) + 1 if a.size else 1
    if a.shape[1] * np.log2(max(base, 2)) < 62:
        key = a @ (base ** np.arange(a.shape[1], dtype=np.int64))
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        return a[first], inverse.reshape(-1)
    uniq, inverse = np.unique(a, axis=0, return_inverse=True)
    return uniq, np.asarray(inverse).reshape(-1)


def _agent_warnings(ro: Rollout, sc) -> list[str]:
    names = tuple(a.name for a in sc.agents)
    if len(ro.agents) != len(names) or ro.agents == names:
        return []  # a count mismatch is an error, raised by discretize
    if sorted(ro.agents) == sorted(names):
        raise RolloutError(
            f"agents {list(ro.agents)} are the scenario's agents in another order "
            f"({list(names)}); the columns must follow the scenario's [[agents]] order",
            file=ro.file,
            line=1 if ro.lines is not None else None,
            field="agents",
        )
    return [f"log agents {list(ro.agents)} taken by position as the scenario's {list(names)}"]


def _time_warnings(ro: Rollout) -> list[str]:
    """A continuous log whose ``t`` steps disagree with its header's ``dt``."""
    if ro.kind != "continuous" or ro.t is None or len(ro.t) < 2 or not ro.dt:
        return []
    steps = np.diff(np.asarray(ro.t, dtype=float))
    bad = np.abs(steps - ro.dt) > 1e-6 + 1e-3 * ro.dt
    if not bad.any():
        return []
    k = int(np.argmax(bad))
    line = ro.line_of(k + 1) if ro.lines is not None else None
    where = f" (line {line})" if line is not None else ""
    return [
        f"t steps disagree with dt = {ro.dt:g}: t[{k + 1}] - t[{k}] = {steps[k]:g}{where}, "
        f"{int(bad.sum())} of {len(steps)} steps differ; reported times are the log's t, and "
        "a loop closes dt after the last sample"
    ]


# ----------------------------------------------------------------------------------------------
# the checks


@lru_cache(maxsize=32)
def _automaton(formula: str):
    from secmarl.ltl import translate

    return translate(formula)


def _letters(path: DiscretePath, wts, aps: frozenset[str] | None) -> list[frozenset[str]]:
    from secmarl.ltl.labels import global_letter

    uniq, inverse = _unique_rows(path.states)
    table = [
        global_letter([wts[i].labels[q] for i, q in enumerate(row)], restrict=aps)
        for row in uniq.tolist()
    ]
    return [table[k] for k in np.asarray(inverse).reshape(-1).tolist()]


def fold_lasso(keys: np.ndarray, loop: int) -> tuple[int, int]:
    """The shortest representation of the lasso ``keys[:loop] (keys[loop:])^omega``.

    Returns ``(n, k)`` such that ``keys[:k] (keys[k:n])^omega`` is the same infinite sequence:
    the cycle is cut to its primitive period, then the prefix's tail that already repeats the
    cycle is folded into it.  Rows of a 2-D ``keys`` are compared as wholes.

    >>> fold_lasso(np.array([5, 1, 2, 1, 2, 1, 2, 1, 2]), 5)
    (3, 1)
    """
    if keys.ndim > 1:
        keys = _unique_rows(keys)[1]
    N = keys.shape[0]
    cyc = keys[loop:]
    L = N - loop
    p = next(d for d in range(1, L + 1) if L % d == 0 and np.array_equal(cyc, np.roll(cyc, -d)))
    f = 0
    if loop > 0:
        j = np.arange(loop)
        match = keys[loop - 1 - j] == cyc[(p - 1 - j) % p]
        f = loop if match.all() else int(np.argmin(match))
    return loop - f + p, loop - f


def _after(aut, prefix: list[frozenset[str]]):
    """``aut`` started in the states it can be in after reading ``prefix`` (subset
    simulation): ``prefix cycle^omega`` is accepted by ``aut`` iff ``cycle^omega`` is accepted
    by the result, so the product search only spans the cycle, however long the prefix."""
    from secmarl.ltl import BuchiAutomaton

    if not prefix:
        return aut
    states = frozenset(aut.initial)
    memo: dict[tuple[frozenset[int], frozenset[str]], frozenset[int]] = {}
    for a in prefix:
        key = (states, a)
        nxt = memo.get(key)
        if nxt is None:
            nxt = memo[key] = aut.step(states, a)
        states = nxt
        if not states:
            break
    return BuchiAutomaton(aut.n_states, tuple(sorted(states)), aut.accepting, aut.edges, aut.aps)


def _check_ltl(sc, wts, path: DiscretePath) -> LTLResult:
    from secmarl.ltl import accepts_lasso, ltl3

    from .counterexample import counterexample

    formula = (sc.task.ltl or "").strip() or "true"
    if path.loop is None:
        letters = _letters(path, wts, None)
        verdict = ltl3(formula, letters)
        cx = None
        if verdict != "satisfied":
            aut = _automaton(formula)
            cx = counterexample(formula, aut, [a & aut.aps for a in letters], None)
        return LTLResult(verdict, formula, "ltl3", cx)
    satisfied = _satisfied_by_semantics(formula, path, wts)
    if satisfied:  # no automaton needed: the translation can cost more than planning did
        return LTLResult("satisfied", formula, "lasso")
    aut = _automaton(formula)
    letters = _letters(path, wts, frozenset(aut.aps))
    ids: dict[frozenset[str], int] = {}
    n, k = fold_lasso(np.array([ids.setdefault(a, len(ids)) for a in letters]), path.loop)
    ok = accepts_lasso(_after(aut, letters[:k]), [], letters[k:n])
    if ok:  # the two semantics disagree: never expected (tests cross-check them); trust both
        return LTLResult("satisfied", formula, "automaton")
    cx = counterexample(formula, aut, letters, path.loop)
    return LTLResult("violated", formula, "automaton", cx)


def _satisfied_by_semantics(formula: str, path: DiscretePath, wts) -> bool | None:
    """Whether the lasso satisfies ``formula`` by the direct LTL semantics on its folded word
    (:func:`secmarl.ltl.evaluate_lasso`: linear in word x formula, no translation); ``None``
    when the formula is too deep for it (the automaton then decides)."""
    from secmarl.ltl import evaluate_lasso

    letters = _letters(path, wts, None)
    ids: dict[frozenset[str], int] = {}
    n, k = fold_lasso(np.array([ids.setdefault(a, len(ids)) for a in letters]), path.loop)
    try:
        return evaluate_lasso(formula, letters[:k], letters[k:n])
    except RecursionError:
        return None


def _copy_masks(sc, wts, copies: str) -> list[int] | None:
    """Per agent, the bit mask of the regions a witness copy may use: ``None`` (every region)
    for ``paper``; for ``task-safe`` the regions that keep the task's invariants, computed by
    the planner's own :func:`secmarl.security.credible.safe_regions` so that ``plan`` and
    ``verify`` mean the same by a credible copy (the copy search stays the verifier's)."""
    if copies == "paper":
        return None
    from secmarl.security.credible import safe_regions

    formula = (sc.task.ltl or "").strip() or "true"
    return [safe_regions(formula, w.labels, len(wts))[i] for i, w in enumerate(wts)]


def _type_a(
    path: DiscretePath, wts, sc, names, crossing="synchronous", allowed=None
) -> TypeAResult:
    if path.loop is None or path.stutter:
        states, loop = path.states, None
    else:  # the same infinite real path, shortest form: steps and copy are unrolled-aligned
        n, loop = fold_lasso(path.states, path.loop)
        states = path.states[:n]
    out = type_a(states, loop, wts, allowed)
    if out.secure and crossing == "any-order":  # every order of every step's switches
        every = type_a_any_order(states, loop, wts, allowed)
        out = out if every.secure else every
    if not out.secure:
        return TypeAResult(
            "insecure",
            agent=sc.agents[out.agent].name,
            step=out.step,
            time=path.time_of(out.step),
        )
    rows = out.copy.tolist()
    copy_loop = out.copy_loop
    if path.stutter:
        copy_loop = len(rows) - 1
    elif copy_loop is not None:  # on the logged path's indexing (it may have been folded)
        rows, copy_loop = unfold_copy(rows, copy_loop, path.loop, len(path.states))
    copy = _named(rows, names)
    return TypeAResult("secure", copy=copy, copy_loop=copy_loop)


def _type_b(path: DiscretePath, wts, sc, names, crossing="synchronous") -> TypeBResult:
    if crossing == "any-order":
        out = type_b_any_order(path.states, None if path.stutter else path.loop, wts)
    else:
        out = type_b(path.states, wts)
    if out.secure:
        return TypeBResult("secure")
    inside = out.intermediate is not None  # exposed inside a step (any-order) or at its end
    q = out.intermediate[out.agent] if inside else int(path.states[out.step, out.agent])
    return TypeBResult(
        "insecure",
        agent=sc.agents[out.agent].name,
        step=out.step,
        time=path.time_of(out.step),
        region=names[q],
        observation=wts[out.agent].observations[q],
        intermediate=tuple(names[r] for r in out.intermediate) if inside else None,
    )


def _finite(sc, wts, path: DiscretePath, kind: str, k: int, done, allowed=None) -> FiniteScores:
    """Finite-log scores of ``path`` read as a finite path (its loop, if any, dropped);
    ``done`` = the ``(ltl, type_a, type_b)`` already computed on exactly that finite path."""
    from dataclasses import replace

    formula = (sc.task.ltl or "").strip() or "true"
    aut = _automaton(formula)
    if done is None:
        path = replace(path, loop=None, stutter=False)
        names = wts[0].states
        ltl = _check_ltl(sc, wts, path)
        ta = (
            _type_a(path, wts, sc, names, allowed=allowed)
            if "A" in kind
            else TypeAResult("not_checked")
        )
        tb = _type_b(path, wts, sc, names) if "B" in kind else TypeBResult("not_checked")
    else:
        ltl, ta, tb = done
    letters = _letters(path, wts, frozenset(aut.aps))
    return finite_scores(letters, aut, ltl.verdict, ta.verdict, tb.verdict, k=k)
