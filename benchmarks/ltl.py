"""Benchmark the built-in LTL -> NBA translator on standard formula lists.

Lists: Etessami and Holzmann (CONCUR'00, 12 formulas), Somenzi and Bloem (CAV'00, 27
formulas) - both as distributed with Spot's ``genltl --eh-patterns / --sb-patterns`` - the
secmarl case study, and families whose minimal Büchi automaton size is known (Cichoń, Czubak and
Jasiński, DepCoS'09: ``GF p1 & ... & GF pn`` needs n+1 states, ``F p1 & ... & F pn`` needs 2^n).

For each formula: states, edges (source/target pairs), transitions (cubes), the median
translation time over ``--repeat`` uncached runs, ``min`` the known minimal size where there is
one, and ``before -> after`` the states/transitions (cubes) of the degeneralized automaton the
result comes from, before and after the reductions.  With Spot importable, Spot's ``"BA"`` sizes
are printed alongside.  The scaling families (``gf``: ``G F p1 & ... & G F pn``, ``f``:
``F p1 & ... & F pn``, ``chain``: ``F (p1 & F (p2 & ... F pn))``) run for ``n = 2 .. 30``; the
``f`` family stops at the first ``n`` over the default state budget.

Run: ``python benchmarks/ltl.py [--repeat 5] [--list eh,sb,case,families,gf,f,chain]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from secmarl.errors import TranslationBudgetError
from secmarl.ltl import parse, spot_available, translate
from secmarl.ltl.reduce import _blake
from secmarl.ltl.translate import _translate_cached, stages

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


SCALING = {
    "gf": (gf, lambda n: n + 1),
    "f": (fconj, lambda n: 2**n),
    "chain": (chain, lambda n: n + 1),
}


def measure(text: str, repeat: int) -> tuple[int, int, int, float]:
    f = parse(text)
    times = []
    for _ in range(repeat):
        _blake.cache_clear()
        t0 = time.perf_counter()
        aut = _translate_cached.__wrapped__(f)
        times.append(time.perf_counter() - t0)
    cubes = sum(len(e.guard.cubes) for e in aut.edges)
    return aut.n_states, len(aut.edges), cubes, statistics.median(times)


def before_after(text: str) -> str:
    """``states/transitions`` of the degeneralized automaton the result comes from, before and
    after the reductions (useless states, bisimulation, direct simulation)."""
    st = stages(parse(text))
    return (
        f"{st['ba_states']}/{st['ba_transitions']} -> "
        f"{st['reduced_states']}/{st['reduced_transitions']}"
    )


def scaling(family: str, ns: range, repeat: int) -> None:
    """Time and states for ``n`` in ``ns``; stops at the first translation over the budget."""
    build, minimum = SCALING[family]
    print(f"{'family':7} {'n':>3} {'states':>7} {'edges':>7} {'ms':>9} {'min':>8}  before -> after")
    for n in ns:
        text = build(n)
        t0 = time.perf_counter()
        try:
            s, e, _, t = measure(text, repeat)
        except TranslationBudgetError as err:
            print(
                f"{family:7} {n:3d}  stopped after {time.perf_counter() - t0:.2f} s "
                f"(stage {err.stage}, size {err.size}, budget {err.limit}); larger n not run"
            )
            return
        print(
            f"{family:7} {n:3d} {s:7d} {e:7d} {t * 1e3:9.2f} {minimum(n):8d}  {before_after(text)}"
        )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5, help="uncached runs per formula (median)")
    p.add_argument(
        "--list",
        default="eh,sb,case,families,gf,f,chain",
        help="comma-separated lists: eh, sb, case, families (small known minima), and the "
        "scaling families gf, f, chain (n = --min-n .. --max-n)",
    )
    p.add_argument("--min-n", type=int, default=2, help="smallest n of the scaling families")
    p.add_argument("--max-n", type=int, default=30, help="largest n of the scaling families")
    args = p.parse_args(argv)
    chosen = set(args.list.split(","))
    rows: list[tuple[str, str, int | None]] = []
    if "eh" in chosen:
        rows += [(f"eh{i}", t, None) for i, t in enumerate(EH, 1)]
    if "sb" in chosen:
        rows += [(f"sb{i}", t, None) for i, t in enumerate(SB, 1)]
    if "case" in chosen:
        rows += [("case", t, None) for t in CASE]
        rows += [(f"disj{i}", t, None) for i, t in enumerate(DISJ, 1)]
    if "families" in chosen:
        rows += [(f"fam{i}", t, m) for i, (t, m) in enumerate(families(), 1)]
    with_spot = spot_available()
    if rows:
        head = f"{'id':6} {'states':>6} {'edges':>6} {'cubes':>6} {'ms':>8} {'min':>4}"
        print(head + "  before -> after" + ("  spot(st/ed)" if with_spot else "") + "  formula")
    total_t = 0.0
    tot_s = tot_e = 0
    for name, text, minimal in rows:
        s, e, c, t = measure(text, args.repeat)
        total_t += t
        tot_s += s
        tot_e += e
        line = f"{name:6} {s:6d} {e:6d} {c:6d} {t * 1e3:8.2f} {minimal or '':>4}  "
        line += f"{before_after(text):>18}"
        if with_spot:
            sp = translate(text, backend="spot")
            line += f"  {sp.n_states:4d}/{len(sp.edges):<6d}"
        print(f"{line}  {text}")
    if rows:
        print(
            f"total: {len(rows)} formulas, {tot_s} states, {tot_e} edges, "
            f"{total_t:.3f} s (median sum)"
        )
    for family in ("gf", "f", "chain"):
        if family in chosen:
            print()
            scaling(family, range(args.min_n, args.max_n + 1), args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
