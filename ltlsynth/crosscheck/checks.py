"""The four checks of a cross-check run for one formula (the package docstring lists them).

Intersection, semantics, cross-comparison and consistency, after LBTT and Spot's ltlcross;
see :mod:`ltlsynth.crosscheck` for what each establishes and how failures are reported.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.compare import find_counterexample
from ltlsynth.automata.language import product
from ltlsynth.crosscheck.grind import grind
from ltlsynth.crosscheck.statespace import (
    _kripke_product,
    _lasso_from,
    _path_lasso,
    accepting_states,
    random_state_space,
)
from ltlsynth.crosscheck.tools import Tool, run_tool
from ltlsynth.crosscheck.words import (
    Lasso,
    _accepts,
    _random_lasso,
    format_word,
    shortest_accepting_lasso,
    witness_lassos,
)
from ltlsynth.errors import ToolError
from ltlsynth.ltl.formula import (
    Formula,
    Not,
)
from ltlsynth.ltl.semantics import holds


# ===================================================================== checking
@dataclass(frozen=True)
class Failure:
    """One detected problem; ``word`` is a lasso witness where there is one, and ``holds``
    says whether the formula holds on it (which tells which automaton is wrong)."""

    check: str  # "tool", "intersection", "semantics", "cross", "consistency"
    formula: str
    tools: tuple[str, ...]
    message: str
    word: Lasso | None = None
    holds: bool | None = None

    def describe(self, aps: Sequence[str] | None = None) -> str:
        """A human-readable paragraph (what failed, the word, on which formula)."""
        text = f"error: [{self.check}] {self.message}\n       formula: {self.formula}"
        if self.word is not None:
            text += f"\n       word: {format_word(self.word, aps)}"
            if self.holds is not None:
                text += f"  (the formula {'holds' if self.holds else 'does not hold'} on it)"
        return text


@dataclass
class Row:
    """Statistics of one translation (one formula, one polarity, one tool)."""

    formula: str
    polarity: str
    tool: str
    status: str
    exit_code: int
    time: float
    states: int | None = None
    edges: int | None = None
    transitions: int | None = None
    acc: int | None = None
    deterministic: bool | None = None
    complete: bool | None = None
    product_states: int | None = None
    failures: int = 0
    message: str = ""


@dataclass
class CrosscheckResult:
    """Everything one crosscheck found: per-translation rows, failures and grind results."""

    tools: list[str]
    formulas: list[str]
    rows: list[Row] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)
    ground: list[tuple[str, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Whether nothing failed."""
        return not self.failures


def _holds(f: Formula, word: Lasso) -> bool:
    return bool(holds(f, list(word[0]), list(word[1])))


def _seed_for(seed: int, f: Formula) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(str(f).encode())])


def check_formula(
    f: Formula,
    tools: Sequence[Tool],
    *,
    lassos: int = 20,
    state_spaces: int = 1,
    state_space_size: int = 50,
    density: float = 0.1,
    timeout: float | None = 30.0,
    seed: int = 0,
    compare: bool = True,
    fail_on_timeout: bool = False,
) -> tuple[list[Row], list[Failure]]:
    """Run every check of the module docstring on one formula; return rows and failures.

    As in ltlcross, a tool that times out is reported (its row has status ``timeout``) and
    left out of the checks, but is not a failure unless ``fail_on_timeout``.
    """
    rng = _seed_for(seed, f)
    neg = Not(f)
    ftext = str(f)
    aps = tuple(sorted(f.aps()))
    rows: list[Row] = []
    failures: list[Failure] = []
    auts: dict[tuple[str, str], Automaton] = {}
    row_of: dict[tuple[str, str], Row] = {}
    names = [t.name for t in tools]
    for pol, g in (("P", f), ("N", neg)):
        for tool in tools:
            run = run_tool(tool, g, timeout)
            row = Row(
                str(g), pol, tool.name, run.status, run.exit_code, run.time, message=run.message
            )
            rows.append(row)
            row_of[(pol, tool.name)] = row
            if run.automaton is None:
                if run.status == "timeout" and not fail_on_timeout:
                    continue
                failures.append(
                    Failure(
                        "tool",
                        ftext,
                        (tool.name,),
                        f"{pol}({tool.name}): {run.status}: {run.message}",
                    )
                )
                row.failures += 1
                continue
            a = run.automaton
            auts[(pol, tool.name)] = a
            row.states, row.edges, row.acc = a.num_states, a.num_edges, a.num_sets
            row.transitions = sum(e.guard.bit_count() for e in a.edges)
            row.deterministic, row.complete = a.is_deterministic(), a.is_complete()

    def blame(*keys: tuple[str, str]) -> None:
        for key in keys:
            if key in row_of:
                row_of[key].failures += 1

    # 1. intersection checks

    for i in names:
        for j in names:
            p, n = auts.get(("P", i)), auts.get(("N", j))
            if p is None or n is None:
                continue
            word = shortest_accepting_lasso(product(p, n))
            if word is not None:
                failures.append(
                    Failure(
                        "intersection",
                        ftext,
                        (i, j) if i != j else (i,),
                        f"P({i})*N({j}) is nonempty; both accept the word",
                        word,
                        _holds(f, word),
                    )
                )
                blame(("P", i), ("N", j))
    # 2. semantics on random lassos
    words = [_random_lasso(aps, rng) for _ in range(lassos)]
    if lassos:
        for aut in auts.values():
            words.extend(witness_lassos(aut))
        words = list(dict.fromkeys(words))
    for t in names:
        for pol in ("P", "N"):
            if (pol, t) not in auts:
                continue
            a = auts[(pol, t)]
            bad = []
            for w in words:
                truth = _holds(f, w)
                want = truth if pol == "P" else not truth
                if _accepts(a, w) != want:
                    bad.append((len(w[0]) + len(w[1]), w, truth, want))
            if bad:
                _, w, truth, want = min(bad, key=lambda b: b[0])
                verb = "rejects" if want else "accepts"
                failures.append(
                    Failure(
                        "semantics",
                        ftext,
                        (t,),
                        f"{pol}({t}) {verb} a word on which {'φ' if pol == 'P' else '¬φ'}"
                        f" {'holds' if want else 'does not hold'}"
                        f" ({len(bad)} of {len(words)} lassos wrong)",
                        w,
                        truth,
                    )
                )
                blame((pol, t))
    # 2b. pairwise language comparison (ltlcross's complement checks): exact when one side
    # is deterministic, else a subset-construction search; words are verified with holds.
    if compare:
        for pol in ("P", "N"):
            present = [t for t in names if (pol, t) in auts]
            for x, i in enumerate(present):
                for j in present[x + 1 :]:
                    ce = find_counterexample(auts[(pol, i)], auts[(pol, j)], seed=seed)
                    if ce is None:
                        continue
                    w = (tuple(ce.prefix), tuple(ce.loop))
                    truth = _holds(f, w)
                    want = truth if pol == "P" else not truth
                    wrong = [t for t in (i, j) if _accepts(auts[(pol, t)], w) != want]
                    failures.append(
                        Failure(
                            "compare",
                            ftext,
                            (i, j),
                            f"{pol}({i}) and {pol}({j}) differ on the word; wrong: "
                            + ",".join(f"{pol}({t})" for t in wrong),
                            w,
                            truth,
                        )
                    )
                    for t in wrong:
                        blame((pol, t))
    # 3./4. cross-comparison and consistency on random state spaces
    for k in range(state_spaces):
        space = random_state_space(aps, state_space_size, density, rng)
        acc: dict[tuple[str, str], frozenset[int]] = {}
        for key, a in auts.items():
            sub, _ = _kripke_product(a, space)
            row_of[key].product_states = (row_of[key].product_states or 0) + len(sub)
            acc[key] = accepting_states(a, space)
        for pol in ("P", "N"):
            present = [t for t in names if (pol, t) in acc]
            groups: dict[frozenset[int], list[str]] = {}
            for t in present:
                groups.setdefault(acc[(pol, t)], []).append(t)
            if len(groups) > 1:
                (s0, g0), *others = sorted(groups.items(), key=lambda kv: -len(kv[1]))
                for s1, g1 in others:
                    diff = sorted(s0 ^ s1)
                    s = diff[0]
                    winner = g0[0] if s in s0 else g1[0]
                    loser = g1 if s in s0 else g0
                    word = _lasso_from(auts[(pol, winner)], space, s)
                    failures.append(
                        Failure(
                            "cross",
                            ftext,
                            (*g0, *g1),
                            f"{{{','.join(pol + '(' + x + ')' for x in g0)}}} disagree with "
                            f"{{{','.join(pol + '(' + x + ')' for x in g1)}}} on state space {k}"
                            f" (state {s}); {pol}({winner}) accepts the word, "
                            f"{','.join(loser)} reject it",
                            word,
                            None if word is None else _holds(f, word),
                        )
                    )
                    for t in (*g0, *g1):
                        blame((pol, t))
        for t in names:
            if ("P", t) in acc and ("N", t) in acc:
                missing = set(range(space.num_states)) - acc[("P", t)] - acc[("N", t)]
                if missing:
                    s = min(missing)
                    word = _path_lasso(space, s)
                    failures.append(
                        Failure(
                            "consistency",
                            ftext,
                            (t,),
                            f"inconsistency between P({t}) and N({t}) on state space {k}: "
                            f"neither accepts any path from state {s}",
                            word,
                            _holds(f, word),
                        )
                    )
                    blame(("P", t), ("N", t))
    return rows, failures


# ===================================================================== driver
def _translator_bug(fails: Sequence[Failure]) -> bool:
    """Whether a failure says more than "a tool timed out" (what ``--grind`` shrinks for)."""
    return any(x.check != "tool" or "timeout" not in x.message for x in fails)


def crosscheck(
    formulas: Iterable[Formula],
    tools: Sequence[Tool],
    *,
    lassos: int = 20,
    state_spaces: int = 1,
    state_space_size: int = 50,
    density: float = 0.1,
    timeout: float | None = 30.0,
    seed: int = 0,
    do_grind: bool = False,
    compare: bool = True,
    fail_on_timeout: bool = False,
    progress: Callable[[str], None] | None = None,
) -> CrosscheckResult:
    """Cross-check ``tools`` on every formula (see the module docstring); never raises on a
    tool's failure.  With ``do_grind`` each failing formula is shrunk (:func:`grind`) and the
    pair (original, smallest still failing) recorded in ``ground``."""
    if not tools:
        raise ToolError("crosscheck needs at least one tool")
    seen_names: set[str] = set()
    for t in tools:
        if t.name in seen_names:
            raise ToolError(f"two tools are named {t.name!r}; name them with NAME=COMMAND")
        seen_names.add(t.name)
    opts = dict(
        lassos=lassos,
        state_spaces=state_spaces,
        state_space_size=state_space_size,
        density=density,
        timeout=timeout,
        seed=seed,
        compare=compare,
        fail_on_timeout=fail_on_timeout,
    )
    res = CrosscheckResult([t.name for t in tools], [])
    for f in dict.fromkeys(formulas):
        res.formulas.append(str(f))
        if progress:
            progress(str(f))
        rows, fails = check_formula(f, tools, **opts)  # type: ignore[arg-type]
        res.rows.extend(rows)
        res.failures.extend(fails)
        if do_grind and _translator_bug(fails):

            def bogus(g: Formula) -> bool:
                return _translator_bug(check_formula(g, tools, **opts)[1])  # type: ignore[arg-type]

            small = grind(f, bogus)
            res.ground.append((str(f), str(small)))
            if small != f:
                _, fails2 = check_formula(small, tools, **opts)  # type: ignore[arg-type]
                res.failures.extend(
                    Failure(x.check, x.formula, x.tools, "(grind) " + x.message, x.word, x.holds)
                    for x in fails2
                )
    return res
