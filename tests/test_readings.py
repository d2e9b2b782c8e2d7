"""The reading for formulas whose H-bounded figure is constant (:mod:`ltlsynth.check.readings`).

Laws: ``bounded_constant`` agrees with the reference finite-trace semantics
(:func:`ltlsynth.ltl.semantics.holds_finite`) on every word over the letters it was given
-- constant means every word of two or more letters gets the one value, not constant comes
with two witness words that the reference reads differently; the env's letters hold every
letter the env shows at sampled points; the accepting rounds equal an independent
computation from the recorded traces.  End to end: the patrol spec's certificate leads with
the reading, and no bundled spec gets a headline that is constant by construction.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.check.readings import (
    READING_ROUNDS,
    accepting_rounds,
    bounded_constant,
    env_letters,
)
from ltlsynth.envs.maps import Dynamics, MapEnv, MapSpec, NamedRegion
from ltlsynth.envs.regions import Box, Disc
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds_finite
from ltlsynth.testing.strategies import formulas

APS = ("a", "b", "c")


def word_sets(word: tuple[int, ...] | list[int], aps: tuple[str, ...] = APS) -> list[set[str]]:
    return [{a for i, a in enumerate(aps) if (v >> i) & 1} for v in word]


letter_sets = st.sets(st.integers(0, 7), min_size=1, max_size=8)


@settings(max_examples=300, deadline=None)
@given(f=formulas(APS, max_depth=4), letters=letter_sets, data=st.data())
def test_bounded_constant_agrees_with_the_finite_trace_semantics(f, letters, data) -> None:
    """Constant: every word over the letters of length 2..9 has the stated value; not
    constant: the two witnesses are words over the letters (of two or more letters) on
    which the reference semantics gives true and false.  Breaks if the progression gets
    one operator's finite-trace reading wrong (e.g. a weak X, or G needing more than the
    last letter)."""
    c = bounded_constant(f, APS, letters)
    if c.constant:
        assert c.decided and c.value is not None
        for _ in range(15):
            w = data.draw(st.lists(st.sampled_from(sorted(letters)), min_size=2, max_size=9))
            assert holds_finite(f, word_sets(w)) == c.value, (f, w)
    elif c.decided:
        assert c.witnesses is not None
        yes, no = c.witnesses
        assert len(yes) >= 2 and len(no) >= 2
        assert set(yes) <= letters and set(no) <= letters
        assert holds_finite(f, word_sets(yes)) and not holds_finite(f, word_sets(no))


@pytest.mark.parametrize(
    ("formula", "letters", "constant", "value"),
    [
        ("G F a & G F b & G !c", [0, 1, 2, 4], True, False),  # a and b never together
        ("G F a & G F b & G !c", [0, 1, 2, 3], False, None),  # a & b somewhere: not constant
        ("G F a", [0, 1], False, None),
        ("G !c", [0, 1, 2, 3], True, True),  # c never holds: G !c is true on every word
        ("F G a", [0, 1], False, None),
        ("G (a -> X b)", [1, 3], True, False),  # a at the last letter needs X b: false
        ("X X true", [0], False, None),  # false on two letters, true on three
        ("a U b", [1, 3], False, None),
    ],
)
def test_bounded_constant_on_families_with_known_answers(formula, letters, constant, value) -> None:
    """Known cases: recurrence over disjoint labels is false by construction, a safety
    property over letters that never break it is true, strong next at the end matters.
    Breaks if the last-letter requirement is computed wrongly."""
    c = bounded_constant(parse(formula), APS, letters)
    assert c.constant == constant
    assert c.value == value


def test_an_exhausted_search_says_not_constant() -> None:
    """A search stopped by its budget is unsure, and unsure is "not constant"."""
    c = bounded_constant(parse("G F a & G F b & G !c"), APS, [0, 1, 2, 4], max_states=0)
    assert not c.constant and not c.decided


# ---------------------------------------------------------------------- the env's letters
region_st = st.one_of(
    st.tuples(st.floats(0, 9), st.floats(0, 9), st.floats(0.2, 4), st.floats(0.2, 4)).map(
        lambda t: Box((t[0], t[1]), (t[0] + t[2], t[1] + t[3]))
    ),
    st.tuples(st.floats(0, 10), st.floats(0, 10), st.floats(0.2, 3)).map(
        lambda t: Disc((t[0], t[1]), t[2])
    ),
)


@settings(max_examples=60, deadline=None)
@given(
    regions=st.lists(
        st.tuples(region_st, st.sampled_from(["a", "b", "c"])), min_size=1, max_size=5
    ),
    absorb=st.booleans(),
)
def test_env_letters_hold_every_letter_the_map_shows(regions, absorb) -> None:
    """Every letter read at 20000 points of the plane (inside and around the area) is
    among the env's letters.  Breaks if a region's extent or the boundary label is left out
    (a letter missed would make a formula look constant when it is not)."""
    named = tuple(NamedRegion(f"r{i}", r, (lab,)) for i, (r, lab) in enumerate(regions))
    dyn = Dynamics(boundary="absorb", boundary_label="out") if absorb else Dynamics()
    env = MapEnv(MapSpec(width=10.0, height=10.0, regions=named, dynamics=dyn))
    names = list(env.label_names)
    cols = list(range(len(names)))
    got, _ = env_letters(env, cols)
    pts = np.random.default_rng(0).uniform(-3, 13, size=(20000, 2))
    lab = env.labels_batch(pts)
    seen = {int(sum(int(x) << i for i, x in enumerate(row))) for row in lab}
    assert seen <= set(got)


def test_the_patrol_map_never_shows_a_and_b_together() -> None:
    """The patrol regions a and b are disjoint, so no letter holds both."""
    from ltlsynth.envs.tasks import patrol

    env = patrol()
    cols = env.label_index(["a", "b", "h"])
    got, how = env_letters(env, cols)
    assert all(v & 3 != 3 for v in got) and "map" in how
    assert {0, 1, 2, 4} <= set(got)


# ---------------------------------------------------------------------- accepting rounds
def _rounds_by_hand(product, letters, qs, aps) -> list[int]:  # type: ignore[no-untyped-def]
    """Rounds per run with Python sets and the automaton's own edges (no product tables)."""
    aut = product.automaton
    sets = set(range(max(aut.num_sets, 1)))
    out = []
    for w, qrow in zip(letters.tolist(), qs.tolist(), strict=True):
        todo, rounds = set(sets), 0
        for t in range(1, len(w)):
            q = qrow[t - 1]
            if q < 0:
                break
            true = {a for i, a in enumerate(aps) if (w[t] >> i) & 1}
            v = sum(1 << i for i, a in enumerate(aut.aps) if a in true)
            edge = next((e for e in aut.edges if e.src == q and (e.guard >> v) & 1), None)
            if edge is None or product.dead[edge.dst]:
                break
            marks = set(edge.marks) if aut.num_sets else {0}
            if todo <= marks:
                rounds += 1
                todo = (sets - marks) or set(sets)
            else:
                todo -= marks
        out.append(rounds)
    return out


@pytest.mark.parametrize("formula", ["G F a & G F b & G !h", "G F a", "F (a & F b)"])
def test_accepting_rounds_equal_an_independent_count(formula) -> None:
    """On random-policy runs of the patrol map, the rounds counted from the traces equal a
    count with sets over the automaton's edges.  Breaks if a round is counted at a single
    set of a generalised condition, or moves into the sink carry marks."""
    from ltlsynth.automata.translate import translate
    from ltlsynth.check.traces import chunk_rng, simulate_chunk
    from ltlsynth.envs.tasks import patrol
    from ltlsynth.product import Product

    env = patrol()
    aut = translate(formula, kind="ldba")
    product = Product(env, aut)
    aps = ("a", "b", "h")
    rng = np.random.default_rng(0)
    steer = rng.integers(0, product.num_env_actions, size=4000)

    def act(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        x = np.asarray(s)[:, 0]
        return np.where(x < 3, 1, steer[: len(q)] % product.num_env_actions)

    tr = simulate_chunk(
        product,
        act,
        64,
        120,
        chunk_rng(0, 0),
        aps=aps,
        label_columns=env.label_index(list(aps)),
        gamma=0.9,
        keep_states=0,
        first_index=0,
    )
    got = accepting_rounds(product, tr.letters, tr.qs, aps)
    assert got.tolist() == _rounds_by_hand(product, tr.letters, tr.qs, aps)


# ---------------------------------------------------------------------- end to end
PATROL_FAST = """\
env patrol
option seed     = 3
option horizon  = 60
option episodes = 8
option cycles   = 2
option runs     = 200
formula
  G F a & G F b & G !h
"""


@pytest.fixture(scope="module")
def patrol_cert(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """A certificate of a short training on the patrol spec (two cycles), without the sound
    bound (which leads where it says something: the next test), and with it."""
    from ltlsynth.check.run import check_policy
    from ltlsynth.pipeline import synthesise

    spec = tmp_path_factory.mktemp("patrol") / "patrol.ltl"
    spec.write_text(PATROL_FAST)
    policy = synthesise(str(spec), None).policy
    return check_policy(policy, threshold=0.5, sound=False)


def test_with_the_sound_bound_the_patrol_certificate_leads_with_what_says_most(
    tmp_path: Path,
) -> None:
    """With the sound bound, the headline is the sound figure where it says something
    (L > 0 or U < 1) and the reading otherwise; never the constant bounded figure."""
    from ltlsynth.check.certificate import Certificate
    from ltlsynth.check.run import check_policy
    from ltlsynth.pipeline import synthesise
    from ltlsynth.policyfile.files import load_policy, save_policy

    spec = tmp_path / "patrol.ltl"
    spec.write_text(PATROL_FAST)
    save_policy(synthesise(str(spec), None).policy, tmp_path / "p.pt")
    cert = check_policy(load_policy(tmp_path / "p.pt"), threshold=0.5)
    says = (cert.sound_lower or 0.0) > 0 or (
        cert.sound_upper if cert.sound_upper is not None else 1.0
    ) < 1
    assert cert.headline == ("sound" if says else "reading")
    assert Certificate.from_json(cert.to_json()).headline == cert.headline


def test_the_patrol_certificate_leads_with_the_reading(patrol_cert, capsys) -> None:  # type: ignore[no-untyped-def]
    """A short training on ``G F a & G F b & G !h``: the bounded figure is 0 by
    construction, so the certificate says so and leads with the reading (its sentence,
    its figures from the runs' rounds, the judgement on it, the CLI's first lines).
    Breaks if the constant figure leads again."""
    from ltlsynth.check.certificate import Certificate, choose_headline, judge
    from ltlsynth.cli.check_cmd import print_certificate

    cert = patrol_cert
    assert cert.bounded_constant and cert.bounded_satisfied == 0
    assert cert.reading == f"accepting-rounds>={READING_ROUNDS}"
    assert choose_headline(cert)["headline"] == cert.headline == "reading"
    assert cert.sentence.startswith(f"P({cert.reading} within 60 steps)")
    assert cert.reading_satisfied is not None and cert.reading_lower is not None
    assert cert.reading_upper is not None
    assert cert.reading_lower <= cert.reading_satisfied / cert.runs <= cert.reading_upper
    assert cert.judgement == judge(cert.reading_lower, cert.reading_upper, 0.5)
    back = Certificate.from_json(cert.to_json())
    assert back.reading == cert.reading and back.bounded_constant
    assert any("not the headline" in n for n in cert.not_established)
    print_certificate(cert, None)
    first, second = capsys.readouterr().out.splitlines()[:2]
    assert first == cert.sentence and second.startswith(f"reading {cert.reading}:")


def test_the_reports_show_the_reading_and_say_the_bounded_figure_is_constant(patrol_cert) -> None:  # type: ignore[no-untyped-def]
    """Both reports carry the reading's section (name, sentence, counts) before the
    H-bounded one, which says it is not the headline."""
    from ltlsynth.report.render import render_html, render_markdown

    cert = patrol_cert
    # the Markdown escapes every piece of text (backslash escapes): read it as its renderer does
    md = re.sub(r"\\([!-/:-@\[-`{-~])", r"\1", render_markdown(cert))
    for text in (render_html(cert), md):
        assert "The reading shown first: accepting-rounds&gt;=2" in text or (
            "The reading shown first: accepting-rounds>=2" in text
        )
        assert text.index("The reading shown first") < text.index("so it is not the headline")
        assert "so it is not the headline" in text


def test_a_certificate_with_a_foreign_reading_or_note_is_refused(patrol_cert) -> None:  # type: ignore[no-untyped-def]
    """The reading's name and note reach the reports, so a certificate file may carry only
    the ones ltlsynth writes; and a version-1 certificate (no reading fields) still loads.
    Breaks if text from a stranger's certificate could reach a report."""
    import json

    from ltlsynth.check.certificate import Certificate
    from ltlsynth.errors import CheckError

    d = json.loads(patrol_cert.to_json())
    from ltlsynth.check.certificate import judgement_rule, verdict_sentence
    from ltlsynth.check.certificate_verify import seal

    def verdict_sentence_of(x: dict) -> str:  # type: ignore[type-arg]
        return verdict_sentence(_bare(x))

    def judgement_rule_of(x: dict) -> str:  # type: ignore[type-arg]
        return judgement_rule(x["threshold"], x["method"])

    def _bare(x: dict) -> object:  # type: ignore[type-arg]
        import dataclasses

        c = Certificate.from_dict(d)
        return dataclasses.replace(c, bounded_constant=False, reading=None)

    for key, bad in (("reading", "<script>x</script>"), ("reading_note", "[click](http://x)")):
        e = seal(dict(d, **{key: bad}))  # a forger who also rewrites the digest
        with pytest.raises(CheckError, match="reading"):
            Certificate.from_dict(e)
    old = {k: v for k, v in d.items() if not k.startswith("reading") and k != "bounded_constant"}
    old["schema_version"] = 1
    # without the reading its sentence and rule are the bounded figure's, as version 1 wrote
    old["sentence"], old["rule"] = verdict_sentence_of(old), judgement_rule_of(old)
    c = Certificate.from_dict(seal(old))
    assert c.reading is None and not c.bounded_constant


def test_every_bundled_spec_has_a_headline_that_is_not_constant_by_construction() -> None:
    """Each bundled spec, with its own map's letters: either its bounded reading is not
    constant, or it is and the reading replaces it -- and then some word over the map's
    letters completes the reading's rounds within the horizon (so the reading is not 0 by
    construction either).  Breaks if a bundled spec would lead with a constant figure."""
    from ltlsynth.automata.translate import translate
    from ltlsynth.data import bundled_spec, spec_names
    from ltlsynth.product import Product, frontier_update
    from ltlsynth.spec import parse_spec

    assert spec_names()
    for name in spec_names():
        spec = parse_spec(bundled_spec(name).read_text(), source=name)
        env = spec.load_env()
        aps = tuple(sorted(spec.formula.aps()))
        binding = spec.binding_map()
        cols = env.label_index([binding[a] for a in aps])
        letters, how = env_letters(env, cols)
        c = bounded_constant(spec.formula, aps, letters, how=how)
        if not c.constant:
            continue
        product = Product(env, translate(spec.formula, kind="ldba"), binding)
        # the letters as automaton letters
        idx = {a: i for i, a in enumerate(aps)}
        auto = {sum(((v >> idx[a]) & 1) << i for i, a in enumerate(product.aps)) for v in letters}
        layer = {(product.q0, product.full, 0)}
        best = 0
        for _ in range(spec.options.horizon):
            nxt = set()
            for q, f, r in layer:
                targets = [q] + [int(t) for t in product.jump_targets[q] if t >= 0]
                for qq in targets:
                    for v in auto:
                        d = int(product.delta[qq, v])
                        if d < 0 or product.dead[d]:
                            continue
                        mk = int(product.marks[qq, v])
                        nf, _ = frontier_update(np.array([f]), np.array([mk]), product.full)
                        done = (f & ~mk) == 0
                        nxt.add((d, int(nf[0]), min(READING_ROUNDS, r + int(done))))
            layer = nxt
            best = max((r for _, _, r in layer), default=0)
            if best >= READING_ROUNDS:
                break
        assert best >= READING_ROUNDS, name


def test_a_region_bound_inline_in_the_spec_is_among_the_letters() -> None:
    """``patrol_ordered`` binds ``pad`` to a disc written in the spec, a label column the
    map itself does not have; its letter must be possible.  Breaks if the letters are read
    from the map's own regions only (``F pad`` would look impossible: false by
    construction)."""
    from ltlsynth.data import bundled_spec
    from ltlsynth.spec import parse_spec

    spec = parse_spec(bundled_spec("patrol_ordered").read_text(), source="patrol_ordered")
    env = spec.load_env()
    aps = tuple(sorted(spec.formula.aps()))
    binding = spec.binding_map()
    got, _ = env_letters(env, env.label_index([binding[a] for a in aps]))
    assert 1 << aps.index("pad") in got
    assert not bounded_constant(spec.formula, aps, got).constant
