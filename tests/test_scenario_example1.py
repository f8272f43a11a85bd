"""The paper's Example 1 as an abstract scenario: the paper's claims, checked by brute force."""

from __future__ import annotations

import itertools

import pytest

from secmarl.abstraction import build_wts
from secmarl.scenario import load_scenario


@pytest.fixture(scope="module")
def wts():
    return build_wts(load_scenario("example1"))


def _is_path(wts, path):
    """Direct reading of the gWTS path definition (Def. 2)."""
    if any(wts[i].index(q) not in wts[i].initial for i, q in enumerate(path[0])):
        return False
    return all(
        wts[i].has_transition(wts[i].index(a[i]), wts[i].index(b[i]))
        for a, b in itertools.pairwise(path)
        for i in range(len(wts))
    )


def _obs(wts, state):
    return tuple(wts[i].observations[wts[i].index(q)] for i, q in enumerate(state))


def _secret(wts, i, q):
    return wts[i].secret[wts[i].index(q)]


def _type_a_copies(wts, path):
    """All copy paths of Def. 5, by enumerating every global path of the same length."""
    names = wts[0].states
    out = []
    for cand in itertools.product(itertools.product(names, repeat=len(wts)), repeat=len(path)):
        if not _is_path(wts, cand):
            continue
        if any(_obs(wts, a) != _obs(wts, b) for a, b in zip(path, cand, strict=True)):
            continue
        if all(
            not (_secret(wts, i, path[j][i]) and _secret(wts, i, cand[j][i]))
            for j in range(len(path))
            for i in range(len(wts))
        ):
            out.append(cand)
    return out


def _type_b_violations(wts, path):
    """Steps j (1-based) at which Def. 6 fails."""
    bad = []
    for j, state in enumerate(path, start=1):
        obs = _obs(wts, state)
        for i, q in enumerate(state):
            if _secret(wts, i, q) and not any(
                obs[k] == obs[i] for k in range(len(state)) if k != i
            ):
                bad.append(j)
                break
    return bad


def test_rows_are_observations(wts):
    for w in wts:
        assert dict(zip(w.states, w.observations, strict=True)) == {
            "A": "y1",
            "F": "y1",
            "B": "y2",
            "E": "y2",
            "C": "y3",
            "D": "y3",
        }
        assert {q for q, s in zip(w.states, w.secret, strict=True) if s} == {"A", "B", "F"}


def test_secure_path_of_the_paper(wts):
    path = (("D", "E"), ("E", "B"))
    assert _is_path(wts, path)
    copies = _type_a_copies(wts, path)
    assert (("C", "E"), ("B", "E")) in copies
    assert _type_b_violations(wts, path) == []


def test_insecure_path_of_the_paper(wts):
    path = (("A", "B"), ("F", "A"))
    assert _is_path(wts, path)
    assert _type_a_copies(wts, path) == []
    assert _type_b_violations(wts, path)[0] == 1


def test_moves_are_grid_neighbours(wts):
    layout = {"A": (0, 0), "F": (0, 1), "B": (1, 0), "E": (1, 1), "C": (2, 0), "D": (2, 1)}
    for w in wts:
        for a, b in itertools.product(w.states, repeat=2):
            ra, ca = layout[a]
            rb, cb = layout[b]
            expected = abs(ra - rb) + abs(ca - cb) <= 1
            assert w.has_transition(w.index(a), w.index(b)) == expected, (a, b)
            if expected:
                assert w.weight(w.index(a), w.index(b)) > 0
