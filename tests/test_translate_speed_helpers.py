"""The helpers behind the translation's speed: successor splitting, colours, stage timers."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import guards as Gd
from ltlsynth.automata import ldba as L
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.minimise import weak_colours
from ltlsynth.automata.profiling import profile_translate, timed_stages
from ltlsynth.automata.translate import translate


@settings(max_examples=200)
@given(
    st.integers(1, 4).flatmap(
        lambda k: st.tuples(
            st.just(k),
            st.lists(st.tuples(st.integers(0, Gd.full(k)), st.integers(0, 5)), max_size=12),
        )
    )
)
def test_split_by_targets_is_the_subset_successor(args):
    """Each valuation lands in exactly the class keyed by the targets whose guards hold there."""
    k, items = args
    full = Gd.full(k)
    got = Gd.split_by_targets(items, full)
    covered = 0
    for targets, cls in got.items():
        assert targets and cls
        assert covered & cls == 0  # classes are disjoint
        covered |= cls
    for v in range(1 << k):
        want = frozenset(t for g, t in items if g >> v & 1)
        hit = [ts for ts, cls in got.items() if cls >> v & 1]
        assert hit == ([want] if want else [])


@settings(max_examples=100)
@given(
    st.integers(1, 3).flatmap(lambda k: st.tuples(st.just(k), st.lists(st.integers(0, Gd.full(k)))))
)
def test_letter_classes_partition_and_respect_every_guard(args):
    """The classes cover every valuation once and each lies inside or outside every guard."""
    k, guards = args
    full = Gd.full(k)
    classes = Gd.letter_classes(guards, full)
    assert sum(c.bit_count() for c in classes) == 1 << k
    union = 0
    for c in classes:
        assert c and union & c == 0
        union |= c
        for g in guards:
            assert c & g in (0, c)


def test_weak_colours_refuse_a_non_weak_scc_and_order_the_rest():
    """An SCC with an unmarked internal edge but all sets inside is not weak; colours rise."""
    full, a = Gd.full(1), Gd.literal(0, 1, True)
    not_weak = Automaton(
        aps=("a",),
        num_states=1,
        initial=(0,),
        edges=(Edge(0, a, 0, frozenset({0})), Edge(0, full & ~a, 0)),
        num_sets=1,
    )
    assert weak_colours(not_weak, [0]) is None
    # 0 (rejecting loop on !a) --a--> 1 (accepting loop): colours rise along the edge.
    weak = Automaton(
        aps=("a",),
        num_states=2,
        initial=(0,),
        edges=(Edge(0, full & ~a, 0), Edge(0, a, 1), Edge(1, full, 1, frozenset({0}))),
        num_sets=1,
    )
    c = weak_colours(weak, [0, 1])
    assert c is not None and c[0] % 2 == 1 and c[1] % 2 == 0 and c[0] < c[1]


def test_stage_timers_add_up_and_are_removed():
    """profile_translate's stages sum to its total; afterwards the portfolio is unpatched."""
    before = (L.asymmetric_ldba, L.semi_determinise, L.tgba_of)
    n, total, stages = profile_translate("G F a & F G b")
    assert n == translate("G F a & F G b").num_states
    assert abs(sum(stages.values()) - total) < 1e-6
    assert "tableau" in stages or "asym" in stages
    assert (L.asymmetric_ldba, L.semi_determinise, L.tgba_of) == before
    try:
        with timed_stages():
            assert L.asymmetric_ldba is not before[0]  # patched inside the block
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    assert L.asymmetric_ldba is before[0]  # restored after an exception too


def test_translate_pauses_the_collector_only_while_it_runs():
    """The cyclic GC is off inside translate and back on afterwards, also after an error."""
    import gc

    import pytest

    from ltlsynth.automata import ldba as ldba_module
    from ltlsynth.errors import ResourceLimitError

    seen = []
    real = ldba_module.ldba_of

    def spy(*args, **kwargs):
        seen.append(gc.isenabled())
        return real(*args, **kwargs)

    assert gc.isenabled()
    ldba_module.ldba_of = spy
    try:
        translate("G F a")
        with pytest.raises(ResourceLimitError):
            translate("G (a -> X X X X X X b)", max_states=3)
    finally:
        ldba_module.ldba_of = real
    assert seen and not any(seen)
    assert gc.isenabled()
