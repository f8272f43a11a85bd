"""The compiled kernel's node store (issue 25) against the Python reference kernel.

The store packs node keys bit by bit (``kernel/codec.hpp``: copy masks as sub-masks of the
copies a region admits; copy relations of the cycle searches as ids of ``8`` bits, widened
when a search outgrows them) into block arrays behind a fingerprinted hash table
(``kernel/store.hpp``).  Whatever the packing, the search must be the reference search node for
node: the same plan and counters as the Python kernel, on searches large enough to grow the
table many times and to fill several key blocks, and with relation ids that start at one bit
(so that nearly every cycle search widens them, rolling back its edge counter each time).
"""

from __future__ import annotations

import dataclasses
import math
import random

import pytest
from test_plan_kernel import _both, _same
from test_plan_oracle import random_wts

from secmarl.abstraction import build_wts
from secmarl.plan import kernel_compiled as _compiled
from secmarl.plan.product_model import _Model
from secmarl.plan.task_automaton import task_automaton
from secmarl.scenario.generate import grid_scenario

pytestmark = pytest.mark.skipif(not _compiled.AVAILABLE, reason="the kernel is not built")


def _one_observation(rng: random.Random, agents: int, regions: int):
    """Agents that all look alike (one observation): many copies, large copy relations."""
    return [
        dataclasses.replace(
            w,
            secret=tuple(rng.random() < 0.15 for _ in range(regions)),
            observations=("y",) * regions,
            initial=tuple(sorted(rng.sample(range(regions), rng.randint(1, 3)))),
        )
        for w in random_wts(rng, agents, regions, density=2.5 / regions)
    ]


def test_relation_ids_widen_without_changing_the_search(monkeypatch):
    monkeypatch.setattr(_compiled, "_RELATION_ID_BITS", 1)
    widest = 1
    for seed in range(16):
        rng = random.Random(seed)
        regions = rng.choice([10, 14, 20])
        wts = _one_observation(rng, 2, regions)
        py, cc = _both(wts, task_automaton("G F a_1 & G F a_2"), "A", 0.5)
        _same(py, cc)
        if not isinstance(cc, tuple):
            widest = max(widest, _compiled.last_memory["relation_id_bits"])
    assert widest >= 4  # widened at least twice (1 -> 2 -> 4) in some search


def _bits(n: int) -> int:
    return 0 if n <= 0 else n.bit_length()


def test_packed_keys_and_a_search_over_many_blocks():
    """A search of more than 2^16 nodes (key blocks of constant size, 13 table growths; the
    plain bound makes it large): the same search, keys of the packed size, under 100 bytes
    of store per node."""
    sc = grid_scenario(2, 6, 6, seed=0)
    wts = build_wts(sc)
    aut = task_automaton(sc.task.ltl)
    py, cc = _both(wts, aut, "AB", sc.task.beta, bound="plain")
    _same(py, cc)
    mem = _compiled.last_memory
    assert mem["nodes"] == cc.nodes > 2**16
    # the layout of kernel/codec.hpp, from the model's tables
    model = _Model(wts, aut, True, True)
    agents, regions = model.M, model.p
    bits = (
        _bits(agents - 1)
        + _bits(aut.n_states - 1)
        + _bits(regions**agents - 1)
        + sum(max(bin(a).count("1") for a in row) for row in model.allowed)
    )
    assert mem["key_bytes"] == math.ceil(bits / 8)
    wide = 8 * (2 + math.ceil(agents / (64 // regions)))  # the search's own key layout
    assert mem["key_bytes"] < wide
    store = mem["node_table"] + mem["node_arrays"] + mem["dominance"] + mem["heap"]
    assert store / mem["nodes"] < 100
