"""Cross-check LTL translators against each other and against ltlsynth's LTL semantics.

The checks follow LBTT (Tauriainen, Heljanko: *Testing LTL formula translation into Büchi
automata*, STTT 4(1), 2002) and Spot's ltlcross, which clones it.  For a formula φ every tool
``i`` translates φ into ``P_i`` and ¬φ into ``N_i``; then

1. **intersection**: ``P_i ⊗ N_j`` is empty for all ``i, j`` (else the shortest lasso word we
   find is accepted by both, so one of them is wrong);
2. **semantics** (ltlsynth's addition): on ``K`` random lasso words ``u·v^ω`` each ``P_i``
   accepts exactly the words where φ holds (:func:`ltlsynth.ltl.semantics.holds`) and each
   ``N_i`` exactly the others;
3. **cross-comparison**: on a random labelled state space ``S`` without deadlocks, the set of
   states of ``S`` from which ``P_i ⊗ S`` has an accepting run is the same for every ``i``
   (likewise for the ``N_i``);
4. **consistency**: for every ``i`` those two sets cover all of ``S``: each infinite path of
   ``S`` satisfies φ or ¬φ, so ``P_i`` or ``N_i`` must accept it.

Every failure carries a lasso word; because we have a semantic oracle, the message also says
whether φ holds on it, which tells which automaton is wrong.  Tools are shell commands with
ltlcross's ``%`` sequences (see :func:`expand_command`) or in-process callables; a tool that
times out, crashes or prints something unreadable is a per-tool failure, never an exception.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import shlex
import signal
import subprocess
import tempfile
import time
import zlib
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from contextlib import suppress
from dataclasses import asdict, dataclass, field

import numpy as np

from ltlsynth._io import write_atomic
from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.graphs import sccs, spread
from ltlsynth.errors import LtlsynthError, ParseError, ToolError
from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Ap,
    Binary,
    Equiv,
    F,
    Formula,
    Implies,
    M,
    Not,
    Or,
    R,
    U,
    Unary,
    W,
    Xor,
    _NAry,
)
from ltlsynth.ltl.formula import G as Glob

__all__ = [
    "SPOT_KINDS",
    "CrosscheckResult",
    "Failure",
    "Lasso",
    "Row",
    "SpotComparison",
    "StateSpace",
    "Tool",
    "ToolRun",
    "accepting_states",
    "canonical_lasso",
    "check_formula",
    "compare_with_spot",
    "crosscheck",
    "expand_command",
    "format_word",
    "grind",
    "mutations",
    "random_state_space",
    "read_automaton",
    "remove_operators",
    "run_tool",
    "shortest_accepting_lasso",
    "spot_difference",
    "spot_translate",
    "summary_table",
    "witness_lassos",
    "write_csv",
    "write_json",
]

Letter = frozenset[str]
#: A lasso word ``prefix · loop^ω`` as two tuples of letters (sets of true AP names).
Lasso = tuple[tuple[Letter, ...], tuple[Letter, ...]]


# ===================================================================== automaton input
def read_automaton(text: str, source: str = "<output>") -> Automaton:
    """Read an automaton printed as HOA, a Spin never claim or in LBTT's format.

    The format is recognised from the first token: ``HOA:``, ``never``, or LBTT's two-number
    header.  Raises :class:`ParseError` for anything else.
    """
    from ltlsynth.automata.lbt import looks_like_lbtt, read_lbtt
    from ltlsynth.automata.neverclaim import looks_like_never_claim, read_never_claim

    body = text.lstrip()
    if body.startswith("HOA:"):
        from ltlsynth.automata import hoa

        return hoa.read_hoa(text, source=source)
    if looks_like_never_claim(body):
        return read_never_claim(text, source)
    if looks_like_lbtt(body):
        return read_lbtt(text, source)
    first = body.splitlines()[0][:40] if body else "empty output"
    raise ParseError(
        f"not an automaton in HOA, never-claim or LBTT format: {first!r}", source=source
    )


# ===================================================================== formula rewriting
def remove_operators(f: Formula, ops: str) -> Formula:
    """Rewrite away the operators named in ``ops`` (ltlcross's ``%[...]`` letters).

    Letters: ``W`` ``M`` ``R`` (release), ``e`` (<->), ``i`` (->), ``^`` (xor), ``F``, ``G``.
    The rewrites are the textbook equivalences, e.g. ``a W b = (a U b) | G a`` and
    ``a M b = b U (a & b)``; a rewritten ``G`` uses ``R`` unless ``R`` is removed too.
    """
    bad = set(ops) - set("WMReiFG^")
    if bad:
        raise ToolError(f"cannot rewrite away operators {''.join(sorted(bad))!r}")
    memo: dict[Formula, Formula] = {}

    def g_of(x: Formula) -> Formula:
        if "G" not in ops:
            return Glob(x)
        if "R" not in ops:
            return R(FALSE, x)
        return Not(U(TRUE, Not(x)))

    def f_of(x: Formula) -> Formula:
        return U(TRUE, x) if "F" in ops else F(x)

    def rw(x: Formula) -> Formula:
        if x in memo:
            return memo[x]
        kids = [rw(c) for c in x.children]
        out: Formula
        if isinstance(x, W) and "W" in ops:
            a, b = kids
            out = Or(U(a, b), g_of(a))
        elif isinstance(x, M) and "M" in ops:
            a, b = kids
            out = U(b, And(a, b))
        elif isinstance(x, R) and "R" in ops:
            a, b = kids
            out = Not(U(Not(a), Not(b)))
        elif isinstance(x, Equiv) and "e" in ops:
            a, b = kids
            out = Or(And(a, b), And(Not(a), Not(b)))
        elif isinstance(x, Implies) and "i" in ops:
            a, b = kids
            out = Or(Not(a), b)
        elif isinstance(x, Xor) and "^" in ops:
            a, b = kids
            out = Or(And(a, Not(b)), And(Not(a), b))
        elif isinstance(x, F):
            out = f_of(kids[0])
        elif isinstance(x, Glob):
            out = g_of(kids[0])
        elif isinstance(x, Unary):
            out = type(x)(kids[0])
        elif isinstance(x, Binary):
            out = type(x)(kids[0], kids[1])
        elif isinstance(x, _NAry):
            out = type(x)(*kids)
        else:
            out = x
        memo[x] = out
        return out

    return rw(f)


def _relabel_map(f: Formula) -> dict[str, str]:
    """APs -> p0..pk-1 unless they all are already named ``p<digits>`` (lbt needs that)."""
    names = sorted(f.aps())
    if all(re.fullmatch(r"p\d+", n) for n in names):
        return {}
    return {n: f"p{i}" for i, n in enumerate(names)}


def _rename(f: Formula, mapping: dict[str, str]) -> Formula:
    if not mapping:
        return f
    memo: dict[Formula, Formula] = {}

    def rw(x: Formula) -> Formula:
        if x in memo:
            return memo[x]
        if isinstance(x, Ap):
            out: Formula = Ap(mapping.get(x.name, x.name))
        elif isinstance(x, Unary):
            out = type(x)(rw(x.arg))
        elif isinstance(x, Binary):
            out = type(x)(rw(x.left), rw(x.right))
        elif isinstance(x, _NAry):
            out = type(x)(*(rw(c) for c in x.args))
        else:
            out = x
        memo[x] = out
        return out

    return rw(f)


# ===================================================================== tools
_SEQ = re.compile(r"%(?:\[([^\]]*)\])?([fslFSLO%])")

#: ltlcross's shorthands: a command that is just one of these words gets the suffix.
SHORTHANDS: dict[str, str] = {"spin": " -f %[WM]s >%O", "lbt": " <%[WM]L >%O"}


@dataclass(frozen=True)
class Tool:
    """A translator: a shell ``command`` with ``%`` sequences, or an in-process ``function``.

    ``function`` maps a formula to an :class:`Automaton`.  :meth:`parse` reads the forms
    ``NAME=COMMAND``, ``{NAME}COMMAND``, a bare command (named by itself), and the built-in
    ``ltlsynth:KIND`` (ltlsynth's own translation, ``KIND`` in ``ldba``, ``tgba``, ``nba``).
    """

    name: str
    command: str = ""
    function: Callable[[Formula], Automaton] | None = field(default=None, compare=False)

    @staticmethod
    def parse(spec: str) -> Tool:
        """Parse a ``--tool`` argument (see the class docstring)."""
        spec = spec.strip()
        if not spec:
            raise ToolError("empty tool specification")
        name, command = "", spec
        m = re.match(r"\{([^}]*)\}\s*(.*)\Z", spec, re.DOTALL)
        if m:
            name, command = m.group(1).strip(), m.group(2).strip()
        else:
            m = re.match(r"([A-Za-z0-9_.:+-]+)=(.*)\Z", spec, re.DOTALL)
            if m:
                name, command = m.group(1), m.group(2).strip()
        if not command:
            raise ToolError(f"tool {spec!r} has no command")
        if command.startswith("ltlsynth:"):
            return Tool.builtin(command.split(":", 1)[1], name or command)
        if command == "spot" or command.startswith("spot:"):
            kind = command.split(":", 1)[1] if ":" in command else "tgba"
            return Tool.spot(kind, name or command)
        words = command.split()
        if not _SEQ.search(command) and words and os.path.basename(words[0]) in SHORTHANDS:
            command += SHORTHANDS[os.path.basename(words[0])]
        return Tool(name or spec, command)

    @staticmethod
    def builtin(kind: str, name: str | None = None) -> Tool:
        """ltlsynth's own translation of ``kind`` (``ldba``, ``tgba``, ``nba``), in-process."""
        if kind not in ("ldba", "tgba", "nba"):
            raise ToolError(f"unknown built-in tool ltlsynth:{kind} (use ldba, tgba or nba)")

        def run(f: Formula) -> Automaton:
            from ltlsynth.automata.translate import translate

            return translate(f, kind=kind)  # type: ignore[arg-type]

        return Tool(name or f"ltlsynth:{kind}", f"ltlsynth:{kind}", run)

    @staticmethod
    def spot(kind: str = "tgba", name: str | None = None) -> Tool:
        """Spot's ``translate`` (its Python bindings, in-process): ``tgba`` or ``ba``.

        ``tgba`` is ``ltl2tgba``'s default (transition-based generalised Büchi, small), ``ba``
        is ``ltl2tgba -B`` (state-based Büchi).  The automaton crosses over as HOA text, so
        it goes through the same reader as any external tool's.  Raises :class:`ToolError`
        when the bindings are not installed (``pip install spottl``).
        """
        if kind not in SPOT_KINDS:
            raise ToolError(f"unknown built-in tool spot:{kind} (use {' or '.join(SPOT_KINDS)})")
        _import_spot()

        def run(f: Formula) -> Automaton:
            return spot_translate(f, kind)

        return Tool(name or ("spot" if kind == "tgba" else f"spot:{kind}"), f"spot:{kind}", run)

    @staticmethod
    def from_function(name: str, function: Callable[[Formula], Automaton]) -> Tool:
        """An in-process tool (e.g. a translator under test written in Python)."""
        return Tool(name, "", function)


#: The built-in Spot tool's kinds and the options of ``spot.translate`` they stand for.
SPOT_KINDS: dict[str, tuple[str, ...]] = {"tgba": ("TGBA", "small"), "ba": ("BA", "small")}


def _import_spot() -> object:
    try:
        import spot
    except ImportError as exc:
        raise ToolError(
            "the built-in tool 'spot' needs Spot's Python bindings (pip install spottl)"
        ) from exc
    return spot


def spot_translate(f: Formula, kind: str = "tgba") -> Automaton:
    """Translate ``f`` with Spot (``kind`` in :data:`SPOT_KINDS`) and read it back from HOA."""
    from ltlsynth.automata.hoa import read_hoa
    from ltlsynth.ltl.printer import to_spot

    spot = _import_spot()
    a = spot.translate(spot.formula(to_spot(f)), *SPOT_KINDS[kind])  # type: ignore[attr-defined]
    return read_hoa(a.to_str("hoa"), source="spot")


@dataclass(frozen=True)
class SpotComparison:
    """Where an automaton's language differs from a formula's, by Spot's exact checks.

    ``too_big`` is a word the automaton accepts although it violates the formula,
    ``too_small`` one that satisfies the formula but is rejected; ``None`` when there is none.
    """

    too_big: Lasso | None
    too_small: Lasso | None

    @property
    def ok(self) -> bool:
        """Whether the languages are equal."""
        return self.too_big is None and self.too_small is None


def _spot_word(word: object, aut: object, spot: object) -> Lasso:
    """A Spot ``twa_word`` as a lasso of letters (each letter a full valuation of the APs)."""
    import buddy  # ships with Spot's bindings

    aps = buddy.bddtrue
    for ap in aut.ap():  # type: ignore[attr-defined]
        aps &= buddy.bdd_ithvar(aut.register_ap(ap))  # type: ignore[attr-defined]
    word.use_all_aps(aps, False)  # type: ignore[attr-defined]
    d = aut.get_dict()  # type: ignore[attr-defined]

    def letter(b: object) -> Letter:
        f = spot.bdd_to_formula(b, d)  # type: ignore[attr-defined]
        lits = list(f) if f.kind() == spot.op_And else [f]  # type: ignore[attr-defined]
        return frozenset(c.ap_name() for c in lits if c.kind() == spot.op_ap)  # type: ignore[attr-defined]

    pre = tuple(letter(b) for b in word.prefix)  # type: ignore[attr-defined]
    return pre, tuple(letter(b) for b in word.cycle)  # type: ignore[attr-defined]


def compare_with_spot(a: Automaton, f: Formula) -> SpotComparison:
    """Decide ``L(a) = L(f)`` with Spot: ``a ⊗ Spot(¬f)`` and ``Spot(f) ⊗ ¬a`` must be empty.

    ``a`` crosses over as HOA (:func:`ltlsynth.automata.hoa.write_hoa`, jumps as copied
    edges).  Its complement is Spot's ``complement_semidet`` (Blahoudek et al., TACAS'16,
    NCSB) when Spot finds it semi-deterministic — every product-ready LDBA is — and
    ``spot.complement`` (determinisation) otherwise.  Raises :class:`ToolError` without Spot.
    """
    from ltlsynth.automata.hoa import write_hoa
    from ltlsynth.ltl.printer import to_spot

    spot = _import_spot()
    sa = spot.automaton(write_hoa(a))  # type: ignore[attr-defined]
    sf = spot.formula(to_spot(f))  # type: ignore[attr-defined]
    neg = spot.translate(spot.formula.Not(sf))  # type: ignore[attr-defined]
    big = sa.intersecting_word(neg)
    too_big = None if big is None else _spot_word(big, sa, spot)
    pos = spot.translate(sf)  # type: ignore[attr-defined]
    small = pos.intersecting_word(_spot_complement(spot, sa))
    too_small = None if small is None else _spot_word(small, pos, spot)
    return SpotComparison(too_big, too_small)


def _spot_complement(spot: object, sa: object) -> object:
    if spot.is_semi_deterministic(sa):  # type: ignore[attr-defined]
        return spot.complement_semidet(sa)  # type: ignore[attr-defined]
    return spot.complement(sa)  # type: ignore[attr-defined]


def spot_difference(x: Automaton, y: Automaton) -> Lasso | None:
    """A word of ``L(x) \\ L(y)`` decided exactly by Spot (``x ⊗ complement(y)``), or ``None``.

    Both automata cross over as HOA; the complement is as in :func:`compare_with_spot`.
    Raises :class:`ToolError` without Spot.
    """
    from ltlsynth.automata.hoa import write_hoa

    spot = _import_spot()
    sx = spot.automaton(write_hoa(x))  # type: ignore[attr-defined]
    sy = spot.automaton(write_hoa(y))  # type: ignore[attr-defined]
    w = sx.intersecting_word(_spot_complement(spot, sy))
    return None if w is None else _spot_word(w, sx, spot)


def expand_command(command: str, f: Formula, tmpdir: str) -> tuple[str, str | None, dict]:
    """Expand ltlcross's ``%`` sequences; return (shell command, output path or None, renaming).

    ``%f %s %l`` are φ in Spot, Spin and LBT syntax (shell-quoted); ``%F %S %L`` name files
    holding them; ``%O`` is a file the tool writes its automaton to (else stdout is read);
    ``%%`` is ``%``.  ``%[WM]s`` first rewrites the listed operators away
    (:func:`remove_operators`).  LBT syntax needs atoms ``p0, p1, ...``: for ``%l``/``%L``
    other names are renamed and the returned mapping (tool name -> ours) undoes it.
    """
    from ltlsynth.ltl import printer

    out_path: str | None = None
    back: dict[str, str] = {}
    counter = [0]

    def text_for(kind: str, ops: str) -> str:
        g = remove_operators(f, ops) if ops else f
        k = kind.lower()
        if k == "f":
            return printer.to_spot(g)
        if k == "s":
            return printer.to_spin(g)
        mapping = _relabel_map(g)
        back.update({v: k2 for k2, v in mapping.items()})
        return printer.to_lbt(_rename(g, mapping))

    def sub(m: re.Match[str]) -> str:
        nonlocal out_path
        ops, kind = m.group(1) or "", m.group(2)
        if kind == "%":
            return "%"
        if kind == "O":
            if out_path is None:
                out_path = os.path.join(tmpdir, "automaton.out")
            return shlex.quote(out_path)
        text = text_for(kind, ops)
        if kind.islower():
            return shlex.quote(text)
        counter[0] += 1
        path = os.path.join(tmpdir, f"formula{counter[0]}.{kind.lower()}tl")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
        return shlex.quote(path)

    return _SEQ.sub(sub, command), out_path, back


@dataclass(frozen=True)
class ToolRun:
    """The outcome of one translation: ``status`` is ``ok``, ``timeout``, ``exit``,
    ``crash`` (an in-process exception) or ``unreadable``."""

    automaton: Automaton | None
    status: str
    time: float
    message: str = ""
    exit_code: int = 0


def _rename_aps(a: Automaton, back: dict[str, str]) -> Automaton:
    if not back:
        return a
    new = tuple(back.get(p, p) for p in a.aps)
    if len(set(new)) != len(new):
        raise ParseError("the tool's automaton names an atom twice after renaming")
    return a.with_(aps=new)


def run_tool(
    tool: Tool, f: Formula, timeout: float | None = None, cwd: str | None = None
) -> ToolRun:
    """Translate ``f`` with ``tool``; failures are returned as a status, never raised.

    The command runs in ``cwd`` (default: the caller's working folder, as ltlcross does, so
    ``./my-ltl2ba %s >%O`` finds the tool); only the ``%F``/``%O`` files live in a temporary
    folder, named by absolute paths.
    """
    start = time.perf_counter()
    if tool.function is not None:
        try:
            a = tool.function(f)
        except Exception as exc:  # a tool under test may fail any way it likes
            return ToolRun(
                None, "crash", time.perf_counter() - start, f"{type(exc).__name__}: {exc}"
            )
        if not isinstance(a, Automaton):
            return ToolRun(None, "unreadable", time.perf_counter() - start, "not an Automaton")
        return ToolRun(a, "ok", time.perf_counter() - start)
    with tempfile.TemporaryDirectory(prefix="ltlsynth-cross-") as tmp:
        try:
            cmd, out_path, back = expand_command(tool.command, f, tmp)
        except LtlsynthError as exc:
            return ToolRun(None, "crash", 0.0, f"cannot print the formula: {exc.one_line()}")
        start = time.perf_counter()
        proc = subprocess.Popen(
            cmd,
            shell=True,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
            cwd=cwd,
        )
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            with suppress(OSError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            return ToolRun(None, "timeout", time.perf_counter() - start, f"after {timeout}s", -1)
        elapsed = time.perf_counter() - start
        if proc.returncode != 0:
            tail = err.decode(errors="replace").strip().splitlines()[-1:] or [""]
            return ToolRun(
                None, "exit", elapsed, f"exit code {proc.returncode}: {tail[0]}", proc.returncode
            )
        if out_path is not None:
            try:
                with open(out_path, encoding="utf-8", errors="replace") as fh:
                    text = fh.read()
            except OSError:
                return ToolRun(None, "unreadable", elapsed, "the tool wrote no output file")
        else:
            text = out.decode(errors="replace")
        try:
            a = _rename_aps(read_automaton(text, source=tool.name), back)
        except LtlsynthError as exc:
            return ToolRun(None, "unreadable", elapsed, exc.one_line())
        return ToolRun(a, "ok", elapsed)


# ===================================================================== graph algorithms
# A marked graph: nodes 0..n-1, succ[x] = list of (y, marks bitmask, valuation or -1 for ε).
_Graph = list[list[tuple[int, int, int]]]


def _accepting_nodes(succ: _Graph, need: int) -> tuple[list[int], list[int]]:
    """Return (component id per node, ids of accepting components).

    A component accepts when its internal edges read at least one letter and carry every
    mark of ``need``.
    """
    comps = sccs([[y for y, _, _ in edges] for edges in succ])
    comp_of = [0] * len(succ)
    for c, nodes in enumerate(comps):
        for x in nodes:
            comp_of[x] = c
    good = []
    for c, nodes in enumerate(comps):
        seen, letter = 0, False
        for x in nodes:
            for y, m, v in succ[x]:
                if comp_of[y] == c:
                    seen |= m
                    letter = letter or v >= 0
        if letter and seen & need == need:
            good.append(c)
    return comp_of, good


def _can_accept(succ: _Graph, need: int) -> list[bool]:
    """For each node: whether an accepting run starts there."""
    comp_of, good = _accepting_nodes(succ, need)
    goodset = set(good)
    pred: list[list[int]] = [[] for _ in succ]
    for x, edges in enumerate(succ):
        for y, _, _ in edges:
            pred[y].append(x)
    return spread(pred, [comp_of[x] in goodset for x in range(len(succ))])


def _simplest(guard: int) -> int:
    """The valuation of a guard with the fewest true atoms (then the smallest)."""
    return min(G.valuations(guard), key=lambda v: (v.bit_count(), v))


def shortest_accepting_lasso(a: Automaton, max_candidates: int = 64) -> Lasso | None:
    """Return a short accepted lasso word of ``a`` (``None`` when its language is empty).

    Among the loop states of the accepting SCCs nearest the initial states (at most
    ``max_candidates``), pick the one minimising ``|prefix| + |loop|``: prefix by 0-1 BFS
    (jumps cost nothing), loop by BFS over (state, marks seen) inside the SCC, so each loop is
    the shortest through that state.  Letters prefer valuations with fewer true atoms.
    """
    k = a.num_sets
    need = (1 << (k + 1)) - 1  # bit k: the loop has read a letter
    letter_bit = 1 << k
    succ: list[list[tuple[int, int, int, int]]] = [[] for _ in range(a.num_states)]
    for e in a.edges:
        m = letter_bit
        for j in e.marks:
            m |= 1 << j
        succ[e.src].append((e.dst, m, e.guard, 1))
    for s, d in a.jumps:
        succ[s].append((d, 0, 0, 0))
    plain: _Graph = [[(y, m, 0 if c else -1) for y, m, _, c in edges] for edges in succ]
    comp_of, good = _accepting_nodes(plain, need)
    if not good:
        return None
    goodset = set(good)
    # 0-1 BFS from the initial states.
    INF = float("inf")
    dist: list[float] = [INF] * a.num_states
    parent: list[tuple[int, int] | None] = [None] * a.num_states
    dq: deque[int] = deque()
    for q in dict.fromkeys(a.initial):
        dist[q] = 0
        dq.append(q)
    while dq:
        x = dq.popleft()
        for y, _, g, c in succ[x]:
            if dist[x] + c < dist[y]:
                dist[y] = dist[x] + c
                parent[y] = (x, g if c else -1)
                dq.appendleft(y) if c == 0 else dq.append(y)
    cands = sorted(
        (q for q in range(a.num_states) if comp_of[q] in goodset and dist[q] < INF),
        key=lambda q: (dist[q], q),
    )[:max_candidates]
    best: tuple[float, int, list[int]] | None = None
    for s in cands:
        if best is not None and dist[s] >= best[0]:
            break
        loop = _shortest_loop(succ, comp_of, s, need)
        if loop is None:
            continue
        total = dist[s] + len(loop)
        if best is None or total < best[0]:
            best = (total, s, loop)
    if best is None:  # pragma: no cover - an accepting SCC always has such a loop
        return None
    _, s, loop_guards = best
    prefix_guards: list[int] = []
    x = s
    while parent[x] is not None:
        p = parent[x]
        assert p is not None
        if p[1] >= 0:
            prefix_guards.append(p[1])
        x = p[0]
    prefix_guards.reverse()

    def letters(gs: Iterable[int]) -> tuple[Letter, ...]:
        return tuple(G.letter_of(_simplest(g), a.aps) for g in gs)

    return canonical_lasso((letters(prefix_guards), letters(loop_guards)))


def canonical_lasso(word: Lasso) -> Lasso:
    """The shortest way to write the same infinite word: loop reduced to its primitive root,
    then the prefix's tail rolled into the loop while it repeats the loop's end."""
    pre, loop = list(word[0]), list(word[1])
    n = len(loop)
    for d in range(1, n + 1):
        if n % d == 0 and loop == loop[:d] * (n // d):
            loop = loop[:d]
            break
    while pre and pre[-1] == loop[-1]:
        pre.pop()
        loop = [loop[-1], *loop[:-1]]
    return tuple(pre), tuple(loop)


def _shortest_loop(
    succ: list[list[tuple[int, int, int, int]]], comp_of: list[int], s: int, need: int
) -> list[int] | None:
    """Guards of the letter edges of a shortest cycle s -> s inside s's SCC seeing ``need``."""
    c = comp_of[s]
    start = (s, 0)
    dist = {start: 0}
    parent: dict[tuple[int, int], tuple[tuple[int, int], int, int]] = {}
    dq: deque[tuple[int, int]] = deque([start])
    goal = (s, need)
    while dq:
        node = dq.popleft()
        if node == goal:
            break
        x, seen = node
        for y, m, g, cost in succ[x]:
            if comp_of[y] != c:
                continue
            nxt = (y, seen | m)
            nd = dist[node] + cost
            if nd < dist.get(nxt, 1 << 60):
                dist[nxt] = nd
                parent[nxt] = (node, g, cost)
                dq.appendleft(nxt) if cost == 0 else dq.append(nxt)
    if goal not in dist:
        return None
    guards: list[int] = []
    node = goal
    while node != start:
        prev, g, cost = parent[node]
        if cost:
            guards.append(g)
        node = prev
    guards.reverse()
    return guards


# ===================================================================== state spaces
@dataclass(frozen=True)
class StateSpace:
    """A finite labelled transition system without deadlocks (LBTT's random "state space").

    ``labels[s]`` is the valuation (over ``aps``) of state ``s``; ``succ[s]`` its successors.
    A path ``s0 s1 ...`` spells the word ``labels[s0] labels[s1] ...``.
    """

    aps: tuple[str, ...]
    labels: tuple[int, ...]
    succ: tuple[tuple[int, ...], ...]

    @property
    def num_states(self) -> int:
        """The number of states."""
        return len(self.labels)

    def letter(self, s: int) -> Letter:
        """The letter (set of true APs) of state ``s``."""
        return G.letter_of(self.labels[s], self.aps)


def random_state_space(
    aps: Sequence[str], num_states: int, density: float, rng: np.random.Generator
) -> StateSpace:
    """Draw a state space: each edge present with probability ``density``, each state given
    at least one successor, each atom true in a state with probability 1/2 (as LBTT does)."""
    if num_states < 1:
        raise ValueError("a state space needs at least one state")
    k = len(aps)
    labels = (
        tuple(int(v) for v in rng.integers(0, 1 << k, size=num_states)) if k else (0,) * num_states
    )
    adj = rng.random((num_states, num_states)) < density
    succ = []
    for s in range(num_states):
        row = [int(t) for t in np.flatnonzero(adj[s])]
        if not row:
            row = [int(rng.integers(0, num_states))]
        succ.append(tuple(row))
    return StateSpace(tuple(aps), labels, tuple(succ))


def _kripke_product(a: Automaton, space: StateSpace) -> tuple[_Graph, dict[tuple[int, int], int]]:
    """The product graph of ``a`` with every state of ``space`` as a possible start."""
    lifted = [G.valuation_of(space.letter(s), a.aps) for s in range(space.num_states)]
    ids: dict[tuple[int, int], int] = {}
    succ: _Graph = []
    queue: deque[tuple[int, int]] = deque()

    def node(s: int, q: int) -> int:
        x = ids.get((s, q))
        if x is None:
            x = ids[(s, q)] = len(succ)
            succ.append([])
            queue.append((s, q))
        return x

    for s in range(space.num_states):
        for q in dict.fromkeys(a.initial):
            node(s, q)
    out, jumps = a.out, a.jumps_from
    while queue:
        s, q = queue.popleft()
        x = ids[(s, q)]
        v = lifted[s]
        for e in out[q]:
            if e.guard >> v & 1:
                m = 0
                for j in e.marks:
                    m |= 1 << j
                for t in space.succ[s]:
                    succ[x].append((node(t, e.dst), m, v))
        for d in jumps[q]:
            succ[x].append((node(s, d), 0, -1))
    return succ, ids


def accepting_states(a: Automaton, space: StateSpace) -> frozenset[int]:
    """The states of ``space`` from which some path spells a word that ``a`` accepts."""
    succ, ids = _kripke_product(a, space)
    ok = _can_accept(succ, (1 << a.num_sets) - 1)
    init = set(a.initial)
    return frozenset(s for (s, q), x in ids.items() if q in init and ok[x])


def _path_lasso(space: StateSpace, s: int) -> Lasso:
    """Some lasso path of ``space`` from ``s`` (first successors until a state repeats)."""
    seen: dict[int, int] = {}
    path: list[int] = []
    while s not in seen:
        seen[s] = len(path)
        path.append(s)
        s = space.succ[s][0]
    i = seen[s]
    return (
        tuple(space.letter(t) for t in path[:i]),
        tuple(space.letter(t) for t in path[i:]),
    )


def _lasso_from(a: Automaton, space: StateSpace, s: int) -> Lasso | None:
    """A word spelt by a path of ``space`` from ``s`` and accepted by ``a``."""
    # The space as an automaton started in s: its product's accepted lassos are such words.
    from ltlsynth.automata.automaton import Edge
    from ltlsynth.automata.language import product

    lifted_aps = tuple(dict.fromkeys(space.aps + a.aps))
    ss_aut_edges = []
    for t in range(space.num_states):
        g = 1 << G.valuation_of(space.letter(t), lifted_aps)
        for u in space.succ[t]:
            ss_aut_edges.append(Edge(t, g, u))
    ss = Automaton(lifted_aps, space.num_states, (s,), tuple(ss_aut_edges), num_sets=0)
    word = shortest_accepting_lasso(product(ss, a))
    if word is None:
        return None
    keep = set(space.aps)
    return (
        tuple(frozenset(x & keep) for x in word[0]),
        tuple(frozenset(x & keep) for x in word[1]),
    )


# ===================================================================== random lassos
def _random_lasso(aps: Sequence[str], rng: np.random.Generator, max_len: int = 4) -> Lasso:
    k = len(aps)

    def letter() -> Letter:
        v = int(rng.integers(0, 1 << k)) if k else 0
        return G.letter_of(v, aps)

    pre = tuple(letter() for _ in range(int(rng.integers(0, max_len + 1))))
    loop = tuple(letter() for _ in range(int(rng.integers(1, max_len + 1))))
    return pre, loop


def witness_lassos(a: Automaton, limit: int = 200) -> list[Lasso]:
    """Accepted lasso words of ``a``, one through each of its first ``limit`` useful edges.

    For an edge ``q -> r`` with ``q`` reachable and an accepting run from ``r``: a shortest
    word leading to ``q``, the edge's letter, then a short lasso accepted from ``r``.  Checking
    every automaton on the witnesses of every other one exercises each edge, which random
    words can miss (a dropped edge of a nondeterministic automaton often hides from them).
    """
    succ: list[list[tuple[int, int, int]]] = [[] for _ in range(a.num_states)]
    for e in a.edges:
        succ[e.src].append((e.dst, e.guard, 1))
    for src, dst in a.jumps:
        succ[src].append((dst, 0, 0))
    dist: dict[int, int] = {}
    parent: dict[int, tuple[int, int, int]] = {}
    dq: deque[int] = deque()
    for q in dict.fromkeys(a.initial):
        dist[q] = 0
        dq.append(q)
    while dq:
        x = dq.popleft()
        for y, g, c in succ[x]:
            if dist[x] + c < dist.get(y, 1 << 60):
                dist[y] = dist[x] + c
                parent[y] = (x, g, c)
                dq.appendleft(y) if c == 0 else dq.append(y)

    def head(q: int) -> tuple[Letter, ...]:
        guards: list[int] = []
        x = q
        while x in parent:
            x, g, c = parent[x]
            if c:
                guards.append(g)
        return tuple(G.letter_of(_simplest(g), a.aps) for g in reversed(guards))

    tails: dict[int, Lasso | None] = {}

    def tail(r: int) -> Lasso | None:
        if r not in tails:
            tails[r] = shortest_accepting_lasso(a.with_(initial=(r,)))
        return tails[r]

    out: list[Lasso] = []
    for e in sorted(a.edges, key=lambda e: (dist.get(e.src, 1 << 60), e))[:limit]:
        if e.src not in dist:
            break
        t = tail(e.dst)
        if t is None:
            continue
        letter = G.letter_of(_simplest(e.guard), a.aps)
        out.append(((*head(e.src), letter, *t[0]), t[1]))
    return out


def _accepts(a: Automaton, word: Lasso) -> bool:
    from ltlsynth.automata.language import accepts

    return accepts(a, list(word[0]), list(word[1]))


def format_word(word: Lasso, aps: Sequence[str] | None = None) -> str:
    """Print a lasso like ltlcross: ``a & !b; cycle{!a; a & b}`` (``aps`` fixes the atoms)."""
    names = sorted(set().union(*word[0], *word[1])) if aps is None else list(aps)

    def letter(x: Letter) -> str:
        if not names:
            return "1"
        return " & ".join(n if n in x else f"!{n}" for n in names)

    parts = [letter(x) for x in word[0]]
    parts.append("cycle{" + "; ".join(letter(x) for x in word[1]) + "}")
    return "; ".join(parts)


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
    from ltlsynth.ltl.semantics import holds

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
    from ltlsynth.automata.language import product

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
        from ltlsynth.automata.language import find_counterexample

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


# ===================================================================== grind
def mutations(f: Formula) -> list[Formula]:
    """Smaller variants of ``f``, smallest first (in the spirit of Spot's ltlgrind).

    Each is a proper subformula of ``f``, or replaces one subformula by one of its children,
    drops an operand of ``&``/``|``, weakens ``a U b`` to ``F b`` (``a R b``/``a W b`` to
    ``G b``/``G a | b``...), replaces an atom by another one of ``f``, or a subformula by
    ``true``/``false``.
    """
    atoms = sorted(f.aps())
    out: dict[Formula, None] = {}

    def variants(x: Formula) -> Iterable[Formula]:
        yield from x.children
        if isinstance(x, _NAry) and len(x.args) > 2:
            for i in range(len(x.args)):
                yield type(x)(*(x.args[:i] + x.args[i + 1 :]))
        if isinstance(x, U):
            yield F(x.right)
        if isinstance(x, M):
            yield F(x.left)
        if isinstance(x, R):
            yield Glob(x.right)
        if isinstance(x, W):
            yield Or(Glob(x.left), x.right)
        if isinstance(x, Ap):
            for n in atoms:
                if n < x.name:
                    yield Ap(n)
        if x not in (TRUE, FALSE):
            yield TRUE
            yield FALSE

    def rebuild(x: Formula) -> Iterable[Formula]:
        yield from variants(x)
        if isinstance(x, Unary):
            for c in rebuild(x.arg):
                yield type(x)(c)
        elif isinstance(x, Binary):
            for c in rebuild(x.left):
                yield type(x)(c, x.right)
            for c in rebuild(x.right):
                yield type(x)(x.left, c)
        elif isinstance(x, _NAry):
            for i, arg in enumerate(x.args):
                for c in rebuild(arg):
                    yield type(x)(*x.args[:i], c, *x.args[i + 1 :])

    for g in [*f.subformulas(), *rebuild(f)]:
        if g != f:
            out.setdefault(g, None)
    return sorted(out, key=lambda g: (g.size(), len(g.aps()), str(g)))


def grind(f: Formula, is_bogus: Callable[[Formula], bool], max_steps: int = 200) -> Formula:
    """Shrink a failing formula: repeatedly move to the smallest failing mutation.

    ``is_bogus`` re-runs the checks on a candidate; at most ``max_steps`` candidates are tried.
    """
    current, tried = f, {f}
    steps = 0
    improved = True
    while improved and steps < max_steps:
        improved = False
        for g in mutations(current):
            if g in tried or (g.size() >= current.size() and len(g.aps()) >= len(current.aps())):
                continue
            tried.add(g)
            steps += 1
            if is_bogus(g):
                current, improved = g, True
                break
            if steps >= max_steps:
                break
    return current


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


# ===================================================================== output
_FIELDS = [
    "formula",
    "polarity",
    "tool",
    "status",
    "exit_code",
    "time",
    "states",
    "edges",
    "transitions",
    "acc",
    "deterministic",
    "complete",
    "product_states",
    "failures",
    "message",
]


def write_csv(result: CrosscheckResult, path: str) -> None:
    """Write one row per (formula, polarity, tool) as CSV, atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=_FIELDS)
    w.writeheader()
    for r in result.rows:
        w.writerow(asdict(r))
    write_atomic(path, buf.getvalue())


def write_json(result: CrosscheckResult, path: str) -> None:
    """Write rows, failures (with words) and grind results as JSON, atomically."""
    doc = {
        "tools": result.tools,
        "formulas": result.formulas,
        "fields": _FIELDS,
        "rows": [asdict(r) for r in result.rows],
        "failures": [
            {
                "check": x.check,
                "formula": x.formula,
                "tools": list(x.tools),
                "message": x.message,
                "word": None
                if x.word is None
                else {
                    "prefix": [sorted(a) for a in x.word[0]],
                    "loop": [sorted(a) for a in x.word[1]],
                },
                "holds": x.holds,
            }
            for x in result.failures
        ],
        "grind": [{"formula": a, "smallest": b} for a, b in result.ground],
        "ok": result.ok,
    }
    write_atomic(path, json.dumps(doc, indent=1, ensure_ascii=False) + "\n")


def summary_table(result: CrosscheckResult) -> str:
    """Per tool: translations ok / failed, total states, edges, acceptance sets, time, failures."""
    head = ["tool", "ok", "failed", "timeout", "states", "edges", "acc", "time(s)", "failures"]
    lines = []
    for t in result.tools:
        rs = [r for r in result.rows if r.tool == t]
        ok = [r for r in rs if r.status == "ok"]
        blamed = sum(1 for x in result.failures if t in x.tools)
        lines.append(
            [
                t,
                str(len(ok)),
                str(sum(1 for r in rs if r.status not in ("ok", "timeout"))),
                str(sum(1 for r in rs if r.status == "timeout")),
                str(sum(r.states or 0 for r in ok)),
                str(sum(r.edges or 0 for r in ok)),
                str(sum(r.acc or 0 for r in ok)),
                f"{sum(r.time for r in rs):.3f}",
                str(blamed),
            ]
        )
    widths = [max(len(x) for x in col) for col in zip(head, *lines, strict=False)]

    def fmt(row: list[str]) -> str:
        cells = zip(row, widths, strict=True)
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(cells))

    out = [fmt(head), fmt(["-" * w for w in widths])] + [fmt(r) for r in lines]
    verdict = (
        "No problem detected."
        if result.ok
        else f"{len(result.failures)} problem(s) detected on "
        f"{len({x.formula for x in result.failures})} formula(s)."
    )
    timeouts = sum(1 for r in result.rows if r.status == "timeout")
    if timeouts and result.ok:
        verdict += f" ({timeouts} translation(s) timed out and were left out of the checks.)"
    return "\n".join(out) + f"\n\n{len(result.formulas)} formula(s) checked. {verdict}"
