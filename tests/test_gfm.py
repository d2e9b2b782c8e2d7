"""Good for MDPs: ``Pmax`` of MDP × LDBA against Storm's ``Pmax=? [φ]``, exactly.

An LDBA used by LCNFQ and the checker must be *good for MDPs* (Hahn, Perez, Schewe, Somenzi,
Trivedi, Wojtczak, TACAS 2020; Sickert, Esparza, Jaax, Křetínský, CAV 2016): on every finite
MDP the maximal probability of reaching an accepting end component of MDP × LDBA, the jumps
being extra actions, equals ``Pmax(φ)``.  Language equivalence does not imply it (see the
planted automaton below).  Our side is the colleague's finite-MDP code
(:func:`ltlsynth.check.mdp.max_ec_probability`: MEC decomposition, maximal reachability);
the reference is Storm's LTL model checking on the same MDP, with its own automata and in
exact rational arithmetic (stormpy's ``build_model[Rational]``).  Random small labelled MDPs
have probabilities in quarters, exact in both binary and decimal.
"""

from __future__ import annotations

import itertools
import random
import tempfile
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

stormpy = pytest.importorskip("stormpy")

from ltlsynth.automata import guards as Gd  # noqa: E402
from ltlsynth.automata.automaton import Automaton, Edge  # noqa: E402
from ltlsynth.automata.compare import check_language  # noqa: E402
from ltlsynth.automata.hoa import read_hoa, write_hoa  # noqa: E402
from ltlsynth.automata.translate import translate  # noqa: E402
from ltlsynth.check.mdp import FiniteMDP, max_ec_probability  # noqa: E402
from ltlsynth.check.prism import export, ltl_to_prism, prism_text  # noqa: E402
from ltlsynth.ltl.formula import TRUE, Formula  # noqa: E402
from ltlsynth.ltl.parser import parse  # noqa: E402
from ltlsynth.testing.strategies import formulas  # noqa: E402

APS = ("a", "b", "c")
TOL = 1e-6

#: (acceptance, generalised, minimise, simplify, HOA round trip): every public LDBA variant.
LDBA_VARIANTS = list(itertools.product(("transition", "state"), *[(True, False)] * 4))


def random_mdp(seed: int, *, max_states: int = 5, aps: tuple[str, ...] = APS) -> FiniteMDP:
    """A random labelled MDP: 1..max_states states, 1..3 actions each, quarter probabilities.

    Every third seed gives a *branchy* MDP (at least two successors per choice), where the
    next label is rarely certain: that is what exposes automata that guess too early.
    """
    rng = random.Random(seed)
    n = rng.randint(1, max_states)
    low = 2 if seed % 3 == 0 else 1
    choices = []
    for _ in range(n):
        rows = []
        for _ in range(rng.randint(1, 3)):
            k = rng.randint(min(low, n), min(3, n))
            succ = rng.sample(range(n), k)
            quarters = [1] * k
            for _ in range(4 - k):
                quarters[rng.randrange(k)] += 1
            rows.append({s: q / 4 for s, q in zip(succ, quarters, strict=True)})
        choices.append(rows)
    labels = [rng.randrange(1 << len(aps)) for _ in range(n)]
    return FiniteMDP.from_choices(choices, labels, aps, initial=rng.randrange(n))


def storm_pmax(mdp: FiniteMDP, f: Formula) -> Fraction:
    """Storm's ``Pmax=? [f]`` from the initial state of ``mdp``, in exact arithmetic."""
    ex = export(mdp)
    assert not ex.shift  # a point start: the formula is read from the initial state
    with tempfile.TemporaryDirectory(prefix="ltlsynth-gfm-") as tmp:
        path = Path(tmp) / "m.nm"
        path.write_text(prism_text(ex), encoding="utf-8")
        prog = stormpy.parse_prism_program(str(path))
    props = stormpy.parse_properties(f"Pmax=? [ {ltl_to_prism(f, ex.names)} ]", prog)
    model = stormpy.build_model[stormpy.Rational](prog, props)
    res = stormpy.model_checking(model, props[0], only_initial_states=True)
    return Fraction(str(res.get_value(model.initial_states[0])))


def _variant(f: Formula, acc: str, gen: bool, mini: bool, simp: bool, hoa: bool) -> Automaton:
    a = translate(f, acceptance=acc, generalised=gen, minimise=mini, simplify=simp)  # type: ignore[arg-type]
    return read_hoa(write_hoa(a)) if hoa else a


def _compare(f: Formula, autos: dict[object, Automaton], mdps: list[FiniteMDP]) -> list[str]:
    """Every (MDP, automaton) where our Pmax differs from Storm's, as readable lines."""
    bad = []
    for i, m in enumerate(mdps):
        ref = float(storm_pmax(m, f))
        for v, a in autos.items():
            ours = max_ec_probability(m, a)
            if abs(ours - ref) > TOL:
                bad.append(f"{f} on MDP {i} with {v}: ours {ours}, Storm {ref}")
    return bad


def _mismatches(f: Formula, mdps: list[FiniteMDP]) -> list[str]:
    """:func:`_compare` for every public LDBA variant of ``translate(f)``."""
    return _compare(f, {v: _variant(f, *v) for v in LDBA_VARIANTS}, mdps)


# ----------------------------------------------------------------------------- the planted bug
def betting_true() -> Automaton:
    """An LDBA for ``true`` that is not good for MDPs: it jumps, then bets on the next letter.

    State 0 reads the first letter (no jumps yet: the first label of an MDP is known before
    anything is chosen, so a bet on it always wins); state 1 waits and may jump to 2
    (betting that ``a`` comes next) or 3 (betting ``!a``); a won bet leads to the accepting
    sink 4.  Every word is accepted (the right bet at step 1 wins), but a jump is taken before
    its letter is seen, so on an MDP whose next label is a coin flip the product accepts with
    probability 1/2 only.
    """
    full, a = Gd.full(1), Gd.literal(0, 1, True)
    return Automaton(
        aps=("a",),
        num_states=5,
        initial=(0,),
        edges=(
            Edge(0, full, 1),
            Edge(1, full, 1),
            Edge(2, a, 4),
            Edge(3, full & ~a, 4),
            Edge(4, full, 4, frozenset({0})),
        ),
        num_sets=1,
        jumps=((1, 2), (1, 3)),
        accepting_part=frozenset({2, 3, 4}),
    )


def test_planted_non_gfm_automaton_is_caught():
    """The betting automaton has the language of ``true`` but fails the Pmax comparison."""
    bad = betting_true()
    assert bad.is_product_ready()
    res = check_language(bad, TRUE)
    assert res.exact and res.counterexample is None  # language tests cannot see the bug
    mdps = [random_mdp(seed, aps=("a",)) for seed in range(30)]
    assert _compare(TRUE, {"betting": bad}, mdps), "no random MDP exposed the planted automaton"
    assert _compare(TRUE, {"ours": translate("true")}, mdps) == []
    # The coin-flip MDP: exactly 1/2.
    coin = FiniteMDP.from_choices([[{0: 0.5, 1: 0.5}], [{0: 0.5, 1: 0.5}]], [0, 1], ("a",))
    assert max_ec_probability(coin, bad) == pytest.approx(0.5, abs=TOL)
    assert max_ec_probability(coin, translate("true")) == pytest.approx(1.0, abs=TOL)


def test_storm_reference_is_exact_on_a_known_value():
    """Storm's side: ``F a`` on a chain that hits ``a`` w.p. 1/4 per try, with a losing exit."""
    m = FiniteMDP.from_choices(
        [[{1: 0.25, 0: 0.5, 2: 0.25}], [{1: 1.0}], [{2: 1.0}]], [0, 1, 0], ("a",)
    )
    assert storm_pmax(m, parse("F a")) == Fraction(1, 2)
    assert max_ec_probability(m, translate("F a")) == pytest.approx(0.5, abs=TOL)


# ----------------------------------------------------------------------------- formulas
#: Classic formulas (Dwyer et al.'s patterns, Somenzi & Bloem, Etessami & Holzmann), the
#: issue's reproducers, and formulas whose LDBAs need genuine jumps.
LITERATURE = [
    "G F a",
    "F G a",
    "G F a & G F b",
    "F G a | G F b",
    "G (a -> F b)",
    "F G a & G F b",
    "a U (b U c)",
    "G (a -> X (b U c))",
    "(F G a | G F b) & (F G b | G F c)",
    "G F (a & X b) | F G c",
    "F (a & X G b)",
    "G (a | F G b)",
    "F G (a | X b)",
    "G b & G F (X b & c)",
    "G (X a | X b) & G F a",
    "G F (a W c)",
    "G F (b & X c)",
    "!(F G (c U b))",
    "GF(!a & (b W a))",
    "a <-> (FG(a | (!b M !a)) & FG(!a | (b W a)))",
    # late jumps into F G safety, merged F G conjuncts, universal-state redirection:
    "FG(a | X!a) & FG(!a | Xa)",
    "F G (a | X b) & F G (b | X !c)",
    "F a | G b",
    "F a | F G b | F G c",
    "F G a & (F G b | F G c)",
]


@pytest.mark.parametrize("text", LITERATURE)
def test_literature_formulas_are_good_for_mdps(text):
    """Every LDBA variant of a literature formula gives Storm's Pmax on random MDPs."""
    mdps = [random_mdp(1000 + i) for i in range(2)]
    assert _mismatches(parse(text), mdps) == []


@settings(max_examples=8)
@given(formulas(APS, max_depth=3), st.integers(0, 10**6))
def test_random_formulas_are_good_for_mdps(f, seed):
    """Random formulas × a random small MDP, every LDBA variant, against Storm."""
    assert _mismatches(f, [random_mdp(seed)]) == []


@pytest.mark.slow
@settings(max_examples=400)
@given(formulas(APS, max_depth=4), st.integers(0, 10**6))
def test_random_formulas_are_good_for_mdps_thoroughly(f, seed):
    """Many random formulas × random MDPs up to 8 states, every LDBA variant (slow)."""
    assert _mismatches(f, [random_mdp(seed, max_states=8), random_mdp(seed + 1)]) == []


@pytest.mark.slow
@pytest.mark.parametrize("text", LITERATURE)
def test_literature_formulas_on_many_mdps(text):
    """Each literature formula on 25 random MDPs up to 8 states (slow)."""
    mdps = [random_mdp(5000 + i, max_states=8) for i in range(25)]
    assert _mismatches(parse(text), mdps) == []
