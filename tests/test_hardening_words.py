"""The lasso-word parser (issue 11): ``cycle`` inside names, long words, positions kept.

On the old code ``text.find("cycle")`` split ``bicycle`` and a label named ``cycle``, and every
letter was parsed with the word's whole prefix as padding (8000 letters took 11 s).
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from secmarl.errors import LTLSyntaxError
from secmarl.ltl import format_word, parse_word

A = frozenset({"a"})


@pytest.mark.parametrize(
    ("word", "expected"),
    [
        ("bicycle; cycle{a}", ((frozenset({"bicycle"}),), (A,))),
        ("cycle; cycle{cycle}", ((frozenset({"cycle"}),), (frozenset({"cycle"}),))),
        ("cycle{cycle & !a}", ((), (frozenset({"cycle"}),))),
        ("cycles & a; cycle {a}", ((frozenset({"cycles", "a"}),), (A,))),
        (
            "a_cycle; recycle; cycle{ 1 }",
            ((frozenset({"a_cycle"}), frozenset({"recycle"})), (frozenset(),)),
        ),
        ('"x;y{}" ; cycle{"cycle{"}', ((frozenset({"x;y{}"}),), (frozenset({"cycle{"}),))),
    ],
)
def test_cycle_inside_names(word, expected):
    assert parse_word(word) == expected


@pytest.mark.parametrize(
    ("word", "position", "words"),
    [
        ("bicycle{a}", 7, "unexpected '{'"),
        ("a; cycle{b", 10, "missing '}'"),
        ('a; "b; cycle{c}', 3, "unterminated"),
        ("a; cycle{b}; cycle{c}", 11, "nothing may follow"),
    ],
)
def test_bad_words_keep_positions(word, position, words):
    with pytest.raises(LTLSyntaxError) as info:
        parse_word(word)
    assert info.value.position == position and words in info.value.message


@pytest.mark.parametrize("form", ["repeated", "distinct", "quoted"])
def test_long_words_parse(form):
    """10^5 letters parse (their speed is benchmarked, not timed here: the machine is shared)."""
    n = 100_000
    if form == "repeated":
        letters = ["a & !b" if k % 2 else "b" for k in range(n)]
    elif form == "distinct":
        letters = [f"p{k} & !q{k}" for k in range(n)]
    else:
        letters = [f'"p {k}" & !q{k}' for k in range(n)]
    word = "; ".join(letters) + "; cycle{a; b}"
    pre, cyc = parse_word(word)
    assert len(pre) == n and cyc == (A, frozenset({"b"}))
    # a late error is reported at its absolute position
    bad = word[: -len("cycle{a; b}")] + "a | b; cycle{a}"
    with pytest.raises(LTLSyntaxError) as info:
        parse_word(bad)
    assert info.value.position == bad.index("a | b")


NAMES = st.sampled_from(
    [
        "a",
        "b",
        "cycle",
        "bicycle",
        "x1",
        "cycle_2",
        "F1",
        "x y",
        "c;d",
        "e{f}",
        'q"r',
        "s\\t",
        "u&v",
    ]
)
LETTERS = st.frozensets(NAMES, max_size=3)


@settings(max_examples=150, deadline=None)
@given(st.lists(LETTERS, max_size=5), st.lists(LETTERS, min_size=1, max_size=4))
def test_format_then_parse_is_the_identity(prefix, cycle):
    text = format_word(prefix, cycle)
    assert parse_word(text) == (tuple(prefix), tuple(cycle))


LITERALS = st.lists(st.tuples(st.booleans(), NAMES), min_size=1, max_size=4)


@settings(max_examples=200, deadline=None)
@given(LITERALS, st.sampled_from([" & ", "&", "  &  "]))
def test_fast_letter_reader_agrees_with_the_ltl_parser(literals, sep):
    from secmarl.ltl.formula import needs_quotes
    from secmarl.ltl.words import _parsed_letter, _quote, _simple_letter

    def show(name):
        return _quote(name) if needs_quotes(name) else name

    chunk = sep.join(("!" if neg else "") + show(name) for neg, name in literals)
    fast = _simple_letter(chunk)
    assert fast is not None, chunk  # the common form never falls back
    assert fast == _parsed_letter(chunk, 0, chunk, None)
