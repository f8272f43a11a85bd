"""Benchmark the built-in LTL -> NBA translator on standard formula lists.

Lists: Etessami and Holzmann (CONCUR'00, 12 formulas), Somenzi and Bloem (CAV'00, 27
formulas) - both as distributed with Spot's ``genltl --eh-patterns / --sb-patterns`` - the
secmarl case study, and families whose minimal Büchi automaton size is known (Cichoń, Czubak and
Jasiński, DepCoS'09: ``GF p1 & ... & GF pn`` needs n+1 states, ``F p1 & ... & F pn`` needs 2^n).

For each formula: states, edges (source/target pairs), transitions (cubes), the median
translation CPU time (``time.process_time``) over ``--repeat`` uncached runs, ``min`` the known
minimal size where there is one, and ``before -> after`` the states/transitions (cubes) of the
degeneralized automaton the result comes from, before and after the reductions. With Spot
importable, Spot's ``"BA"`` sizes are printed alongside. The scaling families (``gf``: ``G F p1
& ... & G F pn``, ``f``: ``F p1 & ... & F pn``, ``chain``: ``F (p1 & F (p2 & ... F pn))``) run
for ``n = 2 .. 30``; the ``f`` family stops at the first ``n`` over the default state budget.

The list ``seq`` holds the planner's sequencing families (``benchmarks/plan.py``): ``seqK``
with ``A`` agents is ``G F (a_k & F (b_k & ... ))`` (``K`` steps) for ``k = 1 .. A``, translated
under the planner's budget (``max_states=1000``, :data:`secmarl.plan.task_automaton.AUTO_LIMIT`),
at the sizes of issue 25 (the largest monolithic case that planned, and the first that did not:
over this budget, where the planner falls back to per-agent automata).

``--compare-simulation`` translates every formula twice in the same run, interleaved: with the
direct simulation of :mod:`secmarl.ltl.reduce` (bitsets over atoms) and with the symbolic
fixpoint it replaced (``_direct_simulation_reference``, little brothers by ``covers``); the two
automata must be identical, and the CPU times and their ratio are printed side by side.

``--simulation-step`` times the simulation reduction alone (``simulation_reduce``, without its
200-state / 2500-transition budget) on the automata the ``seq`` rows feed it, both ways: the
bitset fixpoint (forced past its 12-proposition limit) and the symbolic one.

Every run ends with the peak resident memory, the total CPU time and a one-line verdict
(the known minima reached, the compared automata identical).  Progress (one line per formula
when stderr is not a terminal) goes to stderr; ``--no-progress`` silences it.

Run: ``python benchmarks/ltl.py [--repeat 5] [--list eh,sb,case,families,seq,gf,f,chain]
[--compare-simulation]``
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, peak_mb, progress, verdict  # noqa: E402

from secmarl.errors import TranslationBudgetError  # noqa: E402
from secmarl.ltl import parse, spot_available, translate  # noqa: E402
from secmarl.ltl import reduce as _reduce  # noqa: E402
from secmarl.ltl.reduce import _blake  # noqa: E402
from secmarl.ltl.translate import _translate_cached, stages  # noqa: E402

EH = [
    "p0 U (p1 & G p2)",
    "p0 U (p1 & X (p2 U p3))",
    "p0 U (p1 & X (p2 & F (p3 & X F (p4 & X F (p5 & X F p6)))))",
    "F (p0 & X G p1)",
    "F (p0 & X (p1 & X F p2))",
    "F (p0 & X (p1 U p2))",
    "F G p0 | G F p1",
    "G (p0 -> (p1 U p2))",
    "G (p0 & X F (p1 & X F (p2 & X F p3)))",
    "G F p0 & G F p1 & G F p2 & G F p3 & G F p4",
    "(p0 U (p1 U p2)) | (p1 U (p2 U p0)) | (p2 U (p0 U p1))",
    "G (p0 -> (p1 U (G p2 | G p3)))",
]

SB = [
    "p0 U p1",
    "p0 U (p1 U p2)",
    "!(p0 U (p1 U p2))",
    "G F p0 -> G F p1",
    "F p0 U G p1",
    "G p0 U p1",
    "!(F F p0 <-> F p1)",
    "!(G F p0 -> G F p1)",
    "!(G F p0 <-> G F p1)",
    "p0 R (p0 | p1)",
    "(X p0 U X p1) | !X (p0 U p1)",
    "(X p0 U p1) | !X (p0 U (p0 & p1))",
    "G (p0 -> F p1) & ((X p0 U p1) | !X (p0 U (p0 & p1)))",
    "G (p0 -> F p1) & ((X p0 U X p1) | !X (p0 U p1))",
    "G (p0 -> F p1)",
    "!G (p0 -> X (p1 R p2))",
    "!(F G p0 | F G p1)",
    "G (F p0 & F p1)",
    "F p0 & F !p0",
    "(X p1 & p2) R X (((p3 U p0) R p2) U (p3 R p2))",
    "(G (p1 | G F p0) & G (p2 | G F !p0)) | G p1 | G p2",
    "(G (p1 | F G p0) & G (p2 | F G !p0)) | G p1 | G p2",
    "!((G (p1 | G F p0) & G (p2 | G F !p0)) | G p1 | G p2)",
    "!((G (p1 | F G p0) & G (p2 | F G !p0)) | G p1 | G p2)",
    "G (p1 | X G p0) & G (p2 | X G !p0)",
    "G (p1 | (X p0 & X !p0))",
    "(p0 U p0) | (p1 U p0)",
]

CASE = ["G F (scan_1 & F (encode_1 & F transmit_2)) & F inspect_2 & G !obs"]
DISJ = ["p | q | s", "(r | q) | ((r -> s) | p)", "G a | G b | G c", "F a | F b"]


def families() -> list[tuple[str, int | None]]:
    out: list[tuple[str, int | None]] = []
    for n in range(1, 6):
        out.append((gf(n), n + 1))
    for n in range(1, 5):
        out.append((fconj(n), 2**n))
    # Cichoń et al. report LTL2BA 25 states, Spot (2009) 31 states, minimum 16
    out.append(("F (p1 & F (p2 & F p3)) & F (q1 & F (q2 & F q3))", 16))
    return out


def gf(n: int) -> str:
    """``G F p1 & ... & G F pn`` (minimum n + 1 states)."""
    return " & ".join(f"G F p{i}" for i in range(1, n + 1))


def fconj(n: int) -> str:
    """``F p1 & ... & F pn`` (minimum 2^n states, see docs/ltl.md)."""
    return " & ".join(f"F p{i}" for i in range(1, n + 1))


def chain(n: int) -> str:
    """``F (p1 & F (p2 & ... F pn))`` (minimum n + 1 states)."""
    text = f"p{n}"
    for i in range(n - 1, 0, -1):
        text = f"p{i} & F ({text})"
    return f"F ({text})"


def seq(steps: int, agents: int) -> str:
    """The planner's ``seqK`` task: ``G F (a_k & F (b_k & ...))`` with ``steps`` letters, per
    agent (``seq2`` = ``G F (goal_k & F home_k)`` up to the names)."""
    names = "abcd"[:steps]
    parts = []
    for k in range(1, agents + 1):
        text = f"{names[-1]}_{k}"
        for name in reversed(names[:-1]):
            text = f"{name}_{k} & F ({text})"
        parts.append(f"G F ({text})")
    return " & ".join(parts)


PLANNER_BUDGET = 1000  # secmarl.plan.task_automaton.AUTO_LIMIT
SEQ = [(2, 7), (2, 8), (3, 5), (3, 6), (4, 3), (4, 4)]  # issue 25: largest done, first failed


@contextlib.contextmanager
def reference_simulation():
    """Translate with the symbolic simulation fixpoint the bitset one replaced."""
    saved = _reduce._simulation
    _reduce._simulation = lambda trans, acc: (
        _reduce._direct_simulation_reference(trans, acc),
        None,
    )
    try:
        yield
    finally:
        _reduce._simulation = saved


def simulation_step(repeat: int) -> bool:
    """``--simulation-step``: the reduction alone, bitset vs symbolic; whether they agree."""
    import secmarl.ltl.alphabet as alphabet_mod

    translate_mod = sys.modules["secmarl.ltl.translate"]
    print(
        f"{'id':8} {'states':>6} {'trans':>6} {'props':>5} {'bitset s':>9} {'symbolic s':>10}"
        f" {'ratio':>7} {'same':>4} {'after':>6}"
    )
    agree = True
    for k, a in SEQ:
        fed = []
        real = translate_mod.simulation_reduce

        def spy(trans, init, acc, *rest, _fed=fed, _real=real):
            _fed.append((trans, init, acc))
            return _real(trans, init, acc, *rest)

        translate_mod.simulation_reduce = spy
        try:
            _translate_timed(parse(seq(k, a)), PLANNER_BUDGET)
        finally:
            translate_mod.simulation_reduce = real
        if not fed:
            continue  # over the planner's budget: no reduction runs
        trans, init, acc = fed[0]
        props = 0
        for ts in trans:
            for p, n, _ in ts:
                props |= p | n
        big = (10**6, 10**8)
        saved = alphabet_mod.MAX_LETTER_VARS
        alphabet_mod.MAX_LETTER_VARS = max(saved, props.bit_count())
        try:
            fast, t_fast = _timed_median(
                _reduce.simulation_reduce, (trans, init, acc, *big), repeat
            )
        finally:
            alphabet_mod.MAX_LETTER_VARS = saved
        with reference_simulation():
            slow, t_slow = _timed_median(
                _reduce.simulation_reduce, (trans, init, acc, *big), repeat
            )
        same = fast == slow
        agree &= same
        print(
            f"seq{k}x{a:<4} {len(trans):6d} {sum(map(len, trans)):6d} {props.bit_count():5d} "
            f"{t_fast:9.2f} {t_slow:10.2f} {t_slow / max(t_fast, 1e-9):6.1f}x "
            f"{'yes' if same else 'NO':>4} {len(fast[0]):6d}",
            flush=True,
        )
    return agree


def _timed_median(f, args: tuple, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.process_time()
        out = f(*args)
        times.append(time.process_time() - t0)
    return out, statistics.median(times)


SCALING = {
    "gf": (gf, lambda n: n + 1),
    "f": (fconj, lambda n: 2**n),
    "chain": (chain, lambda n: n + 1),
}


def _translate_timed(f, max_states: int | None):
    _blake.cache_clear()
    t0 = time.process_time()
    try:
        if max_states is None:
            aut = _translate_cached.__wrapped__(f)
        else:
            aut = _translate_cached.__wrapped__(f, max_states)
    except TranslationBudgetError as err:
        return err, time.process_time() - t0
    return aut, time.process_time() - t0


def measure(text: str, repeat: int, max_states: int | None = None, compare: bool = False):
    """``(automaton or budget error, median CPU s[, reference's automaton, its median])``."""
    f = parse(text)
    times, ref_times = [], []
    aut = ref = None
    for _ in range(repeat):  # interleaved: the load is the same for both
        aut, t = _translate_timed(f, max_states)
        times.append(t)
        if compare:
            with reference_simulation():
                ref, t = _translate_timed(f, max_states)
            ref_times.append(t)
    if not compare:
        return aut, statistics.median(times)
    return aut, statistics.median(times), ref, statistics.median(ref_times)


def _same(a, b) -> bool:
    if isinstance(a, TranslationBudgetError) or isinstance(b, TranslationBudgetError):
        return type(a) is type(b) and str(a) == str(b)
    return a == b


def _sizes(aut) -> tuple[int, int, int]:
    return aut.n_states, len(aut.edges), sum(len(e.guard.cubes) for e in aut.edges)


def before_after(text: str, max_states: int | None = None) -> str:
    """``states/transitions`` of the degeneralized automaton the result comes from, before and
    after the reductions (useless states, bisimulation, direct simulation)."""
    st = stages(parse(text)) if max_states is None else stages(parse(text), max_states)
    return (
        f"{st['ba_states']}/{st['ba_transitions']} -> "
        f"{st['reduced_states']}/{st['reduced_transitions']}"
    )


def scaling(family: str, ns: range, repeat: int, bar=None, compare: bool = False) -> tuple:
    """CPU time and states for ``n`` in ``ns``; stops at the first translation over the budget.

    Returns ``(every n reached the known minimum, every automaton equal to the reference
    simulation's)``."""
    build, minimum = SCALING[family]
    head = f"{'family':7} {'n':>3} {'states':>7} {'edges':>7} {'CPU ms':>9} {'min':>8}"
    if compare:
        head += f" {'ref ms':>9} {'ref/new':>7} {'same':>4}"
    print(head + "  before -> after")
    minimal = same = True
    for n in ns:
        text = build(n)
        got = measure(text, repeat, None, compare)
        aut, t = got[:2]
        extra = ""
        if compare:
            ok = _same(aut, got[2])
            same &= ok
            extra = f" {got[3] * 1e3:9.2f} {got[3] / max(t, 1e-9):6.1f}x {'yes' if ok else 'NO':>4}"
        if bar is not None:
            bar.advance()
        if isinstance(aut, TranslationBudgetError):
            print(
                f"{family:7} {n:3d}  stopped after {t:.2f} CPU s "
                f"(stage {aut.stage}, size {aut.size}, budget {aut.limit}){extra}; "
                "larger n not run"
            )
            return minimal, same
        s, e, _ = _sizes(aut)
        minimal &= s == minimum(n)
        print(
            f"{family:7} {n:3d} {s:7d} {e:7d} {t * 1e3:9.2f} {minimum(n):8d}{extra}  "
            f"{before_after(text)}"
        )
    return minimal, same


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5, help="uncached runs per formula (median)")
    p.add_argument(
        "--list",
        default="eh,sb,case,families,gf,f,chain",
        help="comma-separated lists: eh, sb, case, families (small known minima), seq (the "
        "planner's sequencing families, issue 25 sizes), and the scaling families gf, f, chain "
        "(n = --min-n .. --max-n)",
    )
    p.add_argument("--min-n", type=int, default=2, help="smallest n of the scaling families")
    p.add_argument("--max-n", type=int, default=30, help="largest n of the scaling families")
    p.add_argument(
        "--compare-simulation",
        action="store_true",
        help="also translate with the symbolic simulation fixpoint (side by side, interleaved)",
    )
    p.add_argument(
        "--simulation-step",
        action="store_true",
        help="only time the simulation reduction on the seq rows' automata, both ways",
    )
    add_progress_flag(p)
    args = p.parse_args(argv)
    if args.simulation_step:
        print(header("benchmarks/ltl.py", argv, "CPU seconds (time.process_time), this process"))
        print()
        agree = simulation_step(args.repeat)
        print(f"\npeak memory {peak_mb():.0f} MB, CPU {time.process_time():.1f} s (whole run)")
        verdict(agree, "same reduced automata both ways" if agree else "reductions DIFFER")
        return 0 if agree else 1
    chosen = set(args.list.split(","))
    compare = args.compare_simulation
    print(header("benchmarks/ltl.py", argv, "CPU seconds (time.process_time), this process"))
    print()
    rows: list[tuple[str, str, int | None, int | None]] = []
    if "eh" in chosen:
        rows += [(f"eh{i}", t, None, None) for i, t in enumerate(EH, 1)]
    if "sb" in chosen:
        rows += [(f"sb{i}", t, None, None) for i, t in enumerate(SB, 1)]
    if "case" in chosen:
        rows += [("case", t, None, None) for t in CASE]
        rows += [(f"disj{i}", t, None, None) for i, t in enumerate(DISJ, 1)]
    if "families" in chosen:
        rows += [(f"fam{i}", t, m, None) for i, (t, m) in enumerate(families(), 1)]
    if "seq" in chosen:
        rows += [(f"seq{k}x{a}", seq(k, a), None, PLANNER_BUDGET) for k, a in SEQ]
    families_chosen = [f for f in ("gf", "f", "chain") if f in chosen]
    n_scaling = len(families_chosen) * max(0, args.max_n - args.min_n + 1)
    bar = progress("ltl.py", len(rows) + n_scaling, args, unit="formulas")
    with_spot = spot_available() and not compare
    if rows:
        head = f"{'id':8} {'states':>6} {'edges':>6} {'cubes':>6} {'CPU ms':>9} {'min':>4}"
        if compare:
            head += f" {'ref ms':>9} {'ref/new':>7} {'same':>4}"
        print(head + "  before -> after" + ("  spot(st/ed)" if with_spot else "") + "  formula")
    total_t = total_ref = 0.0
    tot_s = tot_e = 0
    all_same = minimal = True
    for name, text, known, budget in rows:
        got = measure(text, args.repeat, budget, compare)
        aut, t = got[:2]
        bar.advance()
        total_t += t
        if compare:
            same = _same(aut, got[2])
            all_same &= same
            total_ref += got[3]
            extra = (
                f" {got[3] * 1e3:9.2f} {got[3] / max(t, 1e-9):6.1f}x {'yes' if same else 'NO':>4}"
            )
        else:
            extra = ""
        if isinstance(aut, TranslationBudgetError):
            line = f"{name:8} over the budget of {budget} states ({aut.stage}) after "
            line += f"{t * 1e3:.2f} ms{extra}"
            print(f"{line}  {text}")
            continue
        s, e, c = _sizes(aut)
        tot_s += s
        tot_e += e
        if known is not None:
            minimal &= s == known
        line = f"{name:8} {s:6d} {e:6d} {c:6d} {t * 1e3:9.2f} {known or '':>4}{extra}  "
        line += f"{before_after(text, budget):>18}"
        if with_spot:
            sp = translate(text, backend="spot")
            line += f"  {sp.n_states:4d}/{len(sp.edges):<6d}"
        print(f"{line}  {text}")
    if rows:
        total = f"total: {len(rows)} formulas, {tot_s} states, {tot_e} edges, "
        total += f"{total_t:.3f} CPU s (median sum)"
        if compare:
            ratio = total_ref / max(total_t, 1e-9)
            total += f"; reference simulation {total_ref:.3f} CPU s ({ratio:.1f}x)"
        print(total)
    for family in families_chosen:
        print()
        ok_min, ok_same = scaling(
            family, range(args.min_n, args.max_n + 1), args.repeat, bar, compare
        )
        minimal &= ok_min
        all_same &= ok_same
    bar.close()
    print(f"\npeak memory {peak_mb():.0f} MB, CPU {time.process_time():.1f} s (whole run)")
    parts = ["known minima reached" if minimal else "some known minimum NOT reached"]
    if compare:
        parts.append(
            "automata identical to the reference simulation's"
            if all_same
            else "automata DIFFER from the reference simulation's"
        )
    verdict(minimal and all_same, "; ".join(parts))
    return 0 if minimal and all_same else 1


if __name__ == "__main__":
    sys.exit(main())
