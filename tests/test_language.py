"""Tests of lasso membership, product, emptiness and counterexamples (automata/language.py)."""

from __future__ import annotations

import itertools

import networkx as nx
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.compare import check_language, equivalent, find_counterexample
from ltlsynth.automata.language import (
    accepts,
    complete,
    find_accepting_lasso,
    intersects,
    is_empty,
    isomorphic,
    jumps_deterministic,
    product,
)
from ltlsynth.errors import AutomatonError

A, B = frozenset({"a"}), frozenset({"b"})
AB, NONE = frozenset({"a", "b"}), frozenset()


def lit(aps: tuple[str, ...], name: str, positive: bool = True) -> int:
    return G.literal(aps.index(name), len(aps), positive)


def gf_a() -> Automaton:
    """The deterministic Büchi automaton of ``G F a``."""
    aps = ("a",)
    return Automaton(
        aps,
        1,
        (0,),
        (Edge(0, lit(aps, "a"), 0, frozenset({0})), Edge(0, lit(aps, "a", False), 0)),
    )


def fg_a_ldba() -> Automaton:
    """``F G a`` as an LDBA: wait in 0, jump to 1, read ``a`` forever."""
    aps = ("a",)
    return Automaton(
        aps,
        2,
        (0,),
        (Edge(0, G.full(1), 0), Edge(1, lit(aps, "a"), 1, frozenset({0}))),
        jumps=((0, 1),),
        accepting_part=frozenset({1}),
    )


def gf_a_and_gf_b() -> Automaton:
    """``G F a & G F b`` with two acceptance sets on one state."""
    aps = ("a", "b")
    a, b = lit(aps, "a"), lit(aps, "b")
    na, nb = lit(aps, "a", False), lit(aps, "b", False)
    return Automaton(
        aps,
        1,
        (0,),
        (
            Edge(0, a & b, 0, frozenset({0, 1})),
            Edge(0, a & nb, 0, frozenset({0})),
            Edge(0, na & b, 0, frozenset({1})),
            Edge(0, na & nb, 0),
        ),
        num_sets=2,
    )


def g_a_safety() -> Automaton:
    """``G a`` with no acceptance sets: every infinite run accepts."""
    return Automaton(("a",), 1, (0,), (Edge(0, lit(("a",), "a"), 0),), num_sets=0)


def union_gfa_gfb() -> Automaton:
    """``G F a | G F b`` as a disjoint union with two initial states."""
    aps = ("a", "b")
    a, b = lit(aps, "a"), lit(aps, "b")
    full = G.full(2)
    return Automaton(
        aps,
        2,
        (0, 1),
        (
            Edge(0, a, 0, frozenset({0})),
            Edge(0, full & ~a, 0),
            Edge(1, b, 1, frozenset({0})),
            Edge(1, full & ~b, 1),
        ),
    )


letters_ab = st.sampled_from([NONE, A, B, AB])
lassos_ab = st.tuples(
    st.lists(letters_ab, max_size=4), st.lists(letters_ab, min_size=1, max_size=4)
)


# ----------------------------------------------------------------- hand-built automata
@given(lassos_ab)
def test_accepts_gf_a(lasso):
    u, v = lasso
    assert accepts(gf_a(), u, v) == any("a" in x for x in v)


@given(lassos_ab)
def test_accepts_fg_a_with_jump(lasso):
    u, v = lasso
    assert accepts(fg_a_ldba(), u, v) == all("a" in x for x in v)


@given(lassos_ab)
def test_accepts_generalised(lasso):
    u, v = lasso
    expected = any("a" in x for x in v) and any("b" in x for x in v)
    assert accepts(gf_a_and_gf_b(), u, v) == expected


@given(lassos_ab)
def test_accepts_no_sets(lasso):
    u, v = lasso
    assert accepts(g_a_safety(), u, v) == all("a" in x for x in (*u, *v))


@given(lassos_ab)
def test_accepts_several_initial_states(lasso):
    u, v = lasso
    expected = any("a" in x for x in v) or any("b" in x for x in v)
    assert accepts(union_gfa_gfb(), u, v) == expected


def test_accepts_lasso_forms_and_letters():
    aut = gf_a()
    assert accepts(aut, ([], [{"a", "zzz"}]))
    assert accepts(aut, [], [{"a": True}])
    assert not accepts(aut, [], [{"a": False, "b": True}])
    assert not accepts(aut, [A, A], [{"zzz"}])

    class Lasso:
        prefix = (NONE,)
        loop = (A, NONE)

    assert accepts(aut, Lasso())


def test_accepts_rejects_bad_lassos():
    with pytest.raises(AutomatonError, match="non-empty"):
        accepts(gf_a(), [A], [])
    with pytest.raises(AutomatonError):
        accepts(gf_a(), [A])
    with pytest.raises(AutomatonError, match="string"):
        accepts(gf_a(), [], ["a"])


def test_jump_cycles_alone_accept_nothing():
    aut = Automaton(("a",), 2, (0,), (), num_sets=0, jumps=((0, 1), (1, 0)))
    assert not accepts(aut, [], [A])
    assert is_empty(aut)
    assert find_accepting_lasso(aut) is None


def test_jumps_in_the_prefix_and_loop():
    # 0 -a-> 1, 1 =ε=> 2, 2 -b / {0}-> 0 : accepts (a b)^ω only through the jump.
    aps = ("a", "b")
    aut = Automaton(
        aps,
        3,
        (0,),
        (Edge(0, lit(aps, "a"), 1), Edge(2, lit(aps, "b"), 0, frozenset({0}))),
        jumps=((1, 2),),
    )
    assert accepts(aut, [], [A, B])
    assert accepts(aut, [AB, B], [AB, AB])
    assert not accepts(aut, [], [A, A])
    assert not accepts(aut.with_(jumps=()), [], [A, B])


# ----------------------------------------------------------------- random automata
@st.composite
def automata(draw, max_states=4, aps=("a", "b"), max_sets=2, jumps=True):
    """Small random automata: any guards, marks, jumps, several initial states."""
    n = draw(st.integers(1, max_states))
    k = len(aps)
    sets = draw(st.integers(0, max_sets))
    full = G.full(k)
    edges = draw(
        st.lists(
            st.builds(
                Edge,
                st.integers(0, n - 1),
                st.integers(0, full),
                st.integers(0, n - 1),
                st.frozensets(st.integers(0, sets - 1), max_size=sets)
                if sets
                else st.just(frozenset()),
            ),
            max_size=3 * n,
        )
    )
    js = (
        draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=2))
        if jumps
        else []
    )
    init = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=2, unique=True))
    return Automaton(tuple(aps), n, tuple(init), tuple(edges), sets, tuple(js))


def accepts_nx(aut: Automaton, u, v) -> bool:
    """An independent oracle: the lasso product as a networkx graph."""
    word = [G.valuation_of(x, aut.aps) for x in (*u, *v)]
    m, n = len(u), len(u) + len(v)
    g = nx.DiGraph()
    for q in range(aut.num_states):
        for i in range(n):
            g.add_node((q, i))
    marks: dict = {}
    letter_edges = set()
    for e in aut.edges:
        for i in range(n):
            if G.contains(e.guard, word[i]):
                d = (e.dst, i + 1 if i + 1 < n else m)
                g.add_edge((e.src, i), d)
                marks.setdefault(((e.src, i), d), set()).update(e.marks)
                letter_edges.add(((e.src, i), d))
    for s, d in aut.jumps:
        for i in range(n):
            g.add_edge((s, i), (d, i))
    reach = set()
    for q in aut.initial:
        reach |= nx.descendants(g, (q, 0)) | {(q, 0)}
    for comp in nx.strongly_connected_components(g.subgraph(reach)):
        inner = [(x, y) for x, y in g.subgraph(comp).edges]
        if not any(e in letter_edges for e in inner):
            continue
        seen = set().union(*(marks.get(e, set()) for e in inner))
        if seen >= set(range(aut.num_sets)):
            return True
    return False


@given(automata(), lassos_ab)
def test_accepts_matches_networkx_oracle(aut, lasso):
    u, v = lasso
    assert accepts(aut, u, v) == accepts_nx(aut, u, v)


def short_lassos(max_prefix=2, max_loop=3):
    letters = [NONE, frozenset({"a"})]
    for lu in range(max_prefix + 1):
        for u in itertools.product(letters, repeat=lu):
            for lv in range(1, max_loop + 1):
                for v in itertools.product(letters, repeat=lv):
                    yield u, v


SHORT = list(short_lassos())


@given(automata(max_states=3, aps=("a",)))
def test_emptiness_agrees_with_short_lassos(aut):
    lasso = find_accepting_lasso(aut)
    assert (lasso is None) == is_empty(aut)
    if lasso is None:
        assert not any(accepts(aut, u, v) for u, v in SHORT)
    else:
        assert accepts(aut, *lasso)
        assert all(isinstance(x, frozenset) for x in (*lasso[0], *lasso[1]))


@given(automata(), st.integers(0, 2**16))
def test_random_lassos_are_accepted(aut, seed):
    lasso = find_accepting_lasso(aut, seed=seed)
    assert (lasso is None) == is_empty(aut)
    if lasso is not None:
        assert accepts(aut, *lasso)


@given(automata(max_states=3), automata(max_states=3, aps=("b", "c")), lassos_ab)
def test_product_is_intersection(a1, a2, lasso):
    u, v = lasso
    p = product(a1, a2)
    assert p.aps == ("a", "b", "c")
    assert accepts(p, u, v) == (accepts(a1, u, v) and accepts(a2, u, v))
    assert intersects(a1, a2) == (not is_empty(p))
    lasso2 = find_accepting_lasso(p)
    if lasso2 is not None:
        assert accepts(a1, *lasso2) and accepts(a2, *lasso2)


# ----------------------------------------------------------------- counterexamples
def test_counterexample_between_hand_built_automata():
    res = check_language(gf_a(), fg_a_ldba())
    cex = res.counterexample
    assert cex is not None
    first, second = accepts(gf_a(), *cex.lasso), accepts(fg_a_ldba(), *cex.lasso)
    assert first != second
    assert (cex.accepted_by == "first") == first
    # the other direction alone: FG a ⊆ GF a holds, GF a ⊄ FG a
    cex2 = find_counterexample(fg_a_ldba(), gf_a())
    assert cex2 is not None and cex2.accepted_by == "second"
    assert accepts(gf_a(), *cex2.lasso) and not accepts(fg_a_ldba(), *cex2.lasso)


def test_equal_automata_have_no_counterexample():
    for aut in (gf_a(), fg_a_ldba(), gf_a_and_gf_b(), union_gfa_gfb(), g_a_safety()):
        assert find_counterexample(aut, aut) is None
        assert equivalent(aut, aut)
    assert check_language(gf_a(), gf_a()).exact
    assert check_language(fg_a_ldba(), fg_a_ldba()).exact
    nondet = union_gfa_gfb().with_(initial=(0,), edges=(*union_gfa_gfb().edges, Edge(0, 1, 1)))
    assert not check_language(nondet, nondet).exact
    with pytest.raises(AutomatonError, match="sampled"):
        equivalent(nondet, nondet, strict=True)
    assert equivalent(fg_a_ldba(), fg_a_ldba(), strict=True)


def test_safety_counterexample_through_dead_subset():
    # G a (no sets) against "true": the subset construction of G a dies on !a.
    true_aut = Automaton(("a",), 1, (0,), (Edge(0, G.full(1), 0),), num_sets=0)
    nd = g_a_safety().with_(jumps=((0, 0),))  # a self-jump makes it nondeterministic
    cex = find_counterexample(nd, true_aut)
    assert cex is not None and cex.accepted_by == "second"
    assert not accepts(nd, *cex.lasso)


def test_complete_adds_a_sink():
    c = complete(g_a_safety())
    assert c.is_complete() and c.num_states == 2 and c.num_sets == 1
    assert not accepts(c, [], [NONE]) and accepts(c, [], [A])
    assert complete(gf_a()) is gf_a() or complete(gf_a()).num_states == 1


@given(automata(max_states=3, aps=("a",), jumps=False), automata(max_states=3, aps=("a",)))
def test_counterexamples_really_separate(a1, a2):
    res = check_language(a1, a2, samples=30)
    cex = res.counterexample
    if cex is not None:
        acc1, acc2 = accepts(a1, *cex.lasso), accepts(a2, *cex.lasso)
        assert acc1 != acc2
        assert cex.accepted_by == ("first" if acc1 else "second")
    elif res.exact:
        assert all(accepts(a1, u, v) == accepts(a2, u, v) for u, v in SHORT)


@given(automata(max_states=3, aps=("a",), jumps=False))
def test_deterministic_comparisons_are_exact(aut):
    # Compare a deterministic automaton with itself made explicit-complete: same language.
    if not aut.is_deterministic():
        return
    res = check_language(aut, complete(aut))
    assert res.exact and res.counterexample is None


def test_isomorphic():
    a = union_gfa_gfb()
    perm = {0: 1, 1: 0}
    b = a.with_(
        initial=(1, 0),
        edges=tuple(Edge(perm[e.src], e.guard, perm[e.dst], e.marks) for e in reversed(a.edges)),
    )
    assert isomorphic(a, b)
    assert not isomorphic(a, b.with_(edges=b.edges[1:]))
    assert not isomorphic(a, b.with_(initial=(1,)))
    assert isomorphic(fg_a_ldba(), fg_a_ldba())
    assert not isomorphic(fg_a_ldba(), fg_a_ldba().with_(jumps=()))
    assert not isomorphic(fg_a_ldba(), fg_a_ldba().with_(accepting_part=None))


# ----------------------------------------------------------------- against formulas
from ltlsynth.automata.translate import translate  # noqa: E402
from ltlsynth.ltl.parser import parse  # noqa: E402
from ltlsynth.ltl.semantics import holds  # noqa: E402
from ltlsynth.testing.strategies import formulas, lasso_words  # noqa: E402

NONDET = [
    "F G a",
    "F G a | G F b",
    "F (a & X G !b)",
    "G F a -> F G b",
    "F G (a | X b)",
    "a U G b",
    "F G a | F G b",
    "(a U b) | F G a",
]


def test_correct_translations_have_no_counterexample():
    for text in [*NONDET, "G F a", "a U b", "G (a -> X b)", "X X a"]:
        f = parse(text)
        for kind in ("ldba", "tgba"):
            aut = translate(f, kind=kind)
            res = check_language(aut, f, samples=60)
            assert res.counterexample is None, (text, kind, res)
            assert res.exact == jumps_deterministic(aut)
            if kind == "ldba":
                assert res.exact  # product-ready LDBAs are complemented exactly


def test_wrong_automaton_for_a_formula():
    cex = find_counterexample(gf_a(), parse("F G a"))
    assert cex is not None and cex.accepted_by == "automaton"
    assert accepts(gf_a(), *cex.lasso) and not holds(parse("F G a"), *cex.lasso)
    assert "violates" in cex.message
    cex2 = find_counterexample(fg_a_ldba(), parse("G F a"))
    assert cex2 is not None and cex2.accepted_by == "formula"
    assert holds(parse("G F a"), *cex2.lasso) and not accepts(fg_a_ldba(), *cex2.lasso)


def mutants(aut: Automaton):
    """Every single-edge mutation: drop it, toggle its marks, redirect it."""
    for i, e in enumerate(aut.edges):
        rest = aut.edges[:i] + aut.edges[i + 1 :]
        yield "drop", aut.with_(edges=rest)
        marks = frozenset() if e.marks else frozenset(range(aut.num_sets))
        yield "marks", aut.with_(edges=(*rest, Edge(e.src, e.guard, e.dst, marks)))
        for d in range(aut.num_states):
            if d != e.dst:
                yield "redirect", aut.with_(edges=(*rest, Edge(e.src, e.guard, d, e.marks)))


def random_lassos(aps, n, seed):
    import random

    rng = random.Random(seed)
    letters = [frozenset(c) for r in range(len(aps) + 1) for c in itertools.combinations(aps, r)]
    return [
        (
            [rng.choice(letters) for _ in range(rng.randrange(4))],
            [rng.choice(letters) for _ in range(1 + rng.randrange(4))],
        )
        for _ in range(n)
    ]


@pytest.mark.parametrize("text", NONDET[:5])
@pytest.mark.parametrize("kind", ["ldba", "tgba", "nba"])
def test_planted_bugs_are_found(text, kind):
    f = parse(text)
    aut = translate(f, kind=kind)
    words = random_lassos(sorted(f.aps()), 150, seed=1)
    changed_count = 0
    for _, mutant in itertools.islice(mutants(aut), 0, None, 2):
        changed = any(accepts(mutant, u, v) != holds(f, u, v) for u, v in words)
        cex = find_counterexample(mutant, f, samples=100)
        if cex is not None:
            acc, truth = accepts(mutant, *cex.lasso), holds(f, *cex.lasso)
            assert acc != truth
            assert cex.accepted_by == ("automaton" if acc else "formula")
        if changed:
            changed_count += 1
            assert cex is not None, (text, kind, mutant)
    assert changed_count > 0


@given(
    formulas(aps=("a", "b"), max_depth=3),
    st.sampled_from(["ldba", "tgba", "nba"]),
    st.integers(0, 10**6),
    st.lists(lasso_words(aps=("a", "b")), min_size=40, max_size=40),
)
def test_random_planted_bugs_are_found(f, kind, pick, words):
    aut = translate(f, kind=kind)
    ms = list(mutants(aut))
    if not ms:
        return
    _, mutant = ms[pick % len(ms)]
    cex = find_counterexample(mutant, f, samples=60)
    if cex is not None:
        assert accepts(mutant, *cex.lasso) != holds(f, *cex.lasso)
    if any(accepts(mutant, u, v) != holds(f, u, v) for u, v in words):
        assert cex is not None


@given(formulas(aps=("a", "b"), max_depth=3), formulas(aps=("a", "b"), max_depth=3))
def test_counterexamples_between_translations(f1, f2):
    a1, a2 = translate(f1, kind="ldba"), translate(f2, kind="tgba")
    res = check_language(a1, a2, samples=40)
    cex = res.counterexample
    if cex is not None:
        assert holds(f1, *cex.lasso) != holds(f2, *cex.lasso)
        assert (cex.accepted_by == "first") == holds(f1, *cex.lasso)
    elif res.exact:
        for u, v in random_lassos(["a", "b"], 30, seed=2):
            assert holds(f1, u, v) == holds(f2, u, v)


@st.composite
def letter_deterministic(draw, max_states=4, aps=("a",), max_sets=2):
    """Random letter-deterministic automata with jumps from lower- to higher-numbered states."""
    n = draw(st.integers(1, max_states))
    k = len(aps)
    sets = draw(st.integers(0, max_sets))
    edges = []
    for q in range(n):
        for v in range(1 << k):
            if draw(st.integers(0, 4)) == 0:
                continue  # no successor on v
            dst = draw(st.integers(0, n - 1))
            marks = draw(st.frozensets(st.integers(0, sets - 1))) if sets else frozenset()
            edges.append(Edge(q, 1 << v, dst, marks))
    jumps = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=3))
    init = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=2, unique=True))
    return Automaton(tuple(aps), n, tuple(init), tuple(edges), sets, tuple(jumps))


@given(automata(max_states=3, aps=("a",)), letter_deterministic())
def test_exact_complement_of_letter_deterministic_automata(x, y):
    res = check_language(x, y, samples=20)
    cex = res.counterexample
    if cex is not None:
        assert accepts(x, *cex.lasso) != accepts(y, *cex.lasso)
    if jumps_deterministic(y) and jumps_deterministic(x):
        assert res.exact
        if cex is None:
            assert all(accepts(x, u, v) == accepts(y, u, v) for u, v in SHORT)


SWEEP = [
    *NONDET,
    "(F G a) & (G F b)",
    "F G a & F G b",
    "F(a & G b) | G F a",
    "G(a | F G b)",
    "X F G a",
    "F (G a | G b)",
]


@pytest.mark.slow
def test_mutation_sweep(capsys):
    """Every single-edge mutant of 14 translations x 3 kinds whose language changed is caught.

    Prints the counts (run with ``pytest -m slow -s -k mutation_sweep``).
    """
    import time

    words = random_lassos(["a", "b"], 400, seed=0)
    counts = {"mutants": 0, "changed": 0, "caught": 0, "exact": 0}
    start = time.perf_counter()
    for text in SWEEP:
        f = parse(text)
        for kind in ("ldba", "tgba", "nba"):
            for _, mutant in mutants(translate(f, kind=kind)):
                counts["mutants"] += 1
                res = check_language(mutant, f)
                counts["exact"] += res.exact
                cex = res.counterexample
                if cex is not None:
                    assert accepts(mutant, *cex.lasso) != holds(f, *cex.lasso)
                if any(accepts(mutant, u, v) != holds(f, u, v) for u, v in words):
                    counts["changed"] += 1
                    assert cex is not None, (text, kind)
                    counts["caught"] += 1
    ms = (time.perf_counter() - start) * 1000 / counts["mutants"]
    with capsys.disabled():
        print(f"\nmutation sweep: {counts}, {ms:.1f} ms per mutant (incl. 400-word oracle)")
