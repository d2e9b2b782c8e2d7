"""The ``.ltl`` spec file: an environment, a binding of the formula's APs, options, a formula.

The format is documented in ``docs/spec-format.md``; in short::

    # comments run from '#' to the end of the line (outside double quotes)
    env mars-melas                  # registry name, maps/x.toml, or package.module:factory
    ap t1 = target1                 # bind an AP to a label of the environment ...
    ap home = disc(30, 40, 5)       # ... or to a region written inline
    option seed = 7                 # typed options, see OPTIONS
    formula                         # the rest of the file is the formula (Spot syntax)
      F (t1 & F t2) & G (t2 -> G t2) & G (u -> G u)

An AP of the formula without an ``ap`` line is bound *implicitly* to the environment's label
of the same name (``u`` above, if the environment has a label ``u``).  Every error is a
:class:`~ltlsynth.errors.SpecError` (or a :class:`~ltlsynth.errors.ParseError` for the
formula) naming ``file:line:column``.  :func:`load_spec` resolves the environment when it
loads the file, so an unknown environment or label is refused before anything else happens.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlsynth.automata.guards import MAX_APS
from ltlsynth.automata.translate import translate
from ltlsynth.config import OPTIONS, Options, format_value, options_table
from ltlsynth.data import bundled_spec
from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.regions import INSIDE, OUTSIDE, Region
from ltlsynth.envs.registry import load_env
from ltlsynth.errors import LtlsynthError, ParseError, SpecError
from ltlsynth.ltl.formula import Formula
from ltlsynth.ltl.parser import parse
from ltlsynth.product import Product, RewardConfig
from ltlsynth.spec_syntax import (
    ENV_RE,
    LABEL_RE,
    NAME_RE,
    NUMBER_RE,
    WORD_RE,
    HeaderLine,
    RegionParser,
    region_text,
    strip_comment,
)

if TYPE_CHECKING:
    from ltlsynth.automata.automaton import Automaton
    from ltlsynth.product import Product, RewardConfig

__all__ = [
    "OPTIONS",
    "Binding",
    "Options",
    "Spec",
    "WithRegions",
    "build_product",
    "find_spec_file",
    "load_spec",
    "parse_spec",
]

#: Resolves ``(env_ref, base_dir)`` to an environment; the default is the registry's.
EnvLoader = Callable[[str, "str | None"], LabelledEnv]

KEYWORDS = ("env", "ap", "option", "formula")
#: The prefix of the label column a region bound inline gets in :class:`WithRegions`.
REGION_LABEL_PREFIX = "@"


# ------------------------------------------------------------------------------ bindings
@dataclass(frozen=True)
class Binding:
    """How an AP of the formula is read: as a label of the environment or as a region.

    ``implicit``: no ``ap`` line; the AP reads the label of its own name.  ``line`` and
    ``column`` locate the binding's value in the file (not part of equality).
    """

    ap: str
    label: str | None = None
    region: Region | None = None
    text: str = field(default="", compare=False)
    implicit: bool = False
    line: int | None = field(default=None, compare=False)
    column: int | None = field(default=None, compare=False)

    @property
    def env_label(self) -> str:
        """The label column of the (region-extended) environment that this AP reads."""
        if self.region is not None:
            return REGION_LABEL_PREFIX + self.ap
        assert self.label is not None
        return self.label


class WithRegions(LabelledEnv):
    """An environment with extra label columns, one per region bound inline in a spec.

    The extra labels are named ``@ap`` and follow the wrapped environment's own labels.
    """

    def __init__(self, env: LabelledEnv, regions: Mapping[str, Region]) -> None:
        self.env = env
        self.regions = dict(regions)
        self.state_dim = env.state_dim
        self.actions = tuple(env.actions)
        self.label_names = tuple(env.label_names) + tuple(self.regions)
        self.ref = env.ref
        self.idle_action = env.idle_action
        self._shapes = tuple(self.regions.values())

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return self.env.reset_batch(n, rng)

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        return self.env.step_batch(states, actions, rng)

    def labels_batch(self, states: np.ndarray) -> np.ndarray:
        own = self.env.labels_batch(states)
        if not self._shapes:
            return own
        extra = np.stack([r.contains(states) for r in self._shapes], axis=1)
        return np.concatenate([own, extra], axis=1)

    def label_clearance(self, states: np.ndarray) -> np.ndarray | None:
        """The wrapped env's clearance and each region's boundary distance, the least of
        them (a lower bound on the distance to a change of any label column); None where one
        of them cannot say."""
        inner = getattr(self.env, "label_clearance", None)
        out = None if inner is None else inner(states)
        if out is None:
            return None
        out = np.asarray(out, dtype=np.float64).copy()
        for region in self._shapes:
            d = region.boundary_distance(np.asarray(states, dtype=np.float64))
            if d is None:
                return None
            np.minimum(out, np.asarray(d, dtype=np.float64), out=out)
        return out

    def box_labels(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(must, may)`` over boxes: the wrapped env's (none must and all may where it has
        no ``box_labels``), then each region's :meth:`Region.box_membership`."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        inner = getattr(self.env, "box_labels", None)
        n_own = len(self.env.label_names)
        if inner is None:
            must = np.zeros((len(lo), n_own), dtype=bool)
            may = np.ones((len(lo), n_own), dtype=bool)
        else:
            must, may = (np.asarray(x, dtype=bool) for x in inner(lo, hi))
        if not self._shapes:
            return must, may
        mem = np.stack([r.box_membership(lo, hi) for r in self._shapes], axis=1)
        return (
            np.concatenate([must, mem == INSIDE], axis=1),
            np.concatenate([may, mem != OUTSIDE], axis=1),
        )

    def __getattr__(self, name: str) -> Any:
        # Everything else (bounds, start_state, spec, ...) is the wrapped environment's.
        if name == "env":
            raise AttributeError(name)
        return getattr(self.env, name)


# ------------------------------------------------------------------------------ the spec
def _default_loader(ref: str, base_dir: str | None) -> LabelledEnv:
    return load_env(ref, base_dir=base_dir)


@dataclass(frozen=True)
class Spec:
    """A parsed spec file.  Two specs are equal when they say the same thing.

    ``bindings`` has one entry per AP of the formula, in sorted AP order (implicit ones
    included); ``text`` and ``sha256`` are the file's own, ``source`` its name, ``base_dir``
    the folder a relative map path is resolved against.
    """

    formula: Formula
    formula_text: str = field(compare=False)
    env_ref: str = ""
    bindings: tuple[Binding, ...] = ()
    options: Options = field(default_factory=Options)
    source: str = field(default="<spec>", compare=False)
    text: str = field(default="", compare=False, repr=False)
    sha256: str = field(default="", compare=False, repr=False)
    base_dir: str | None = field(default=None, compare=False, repr=False)
    env_position: tuple[int, int] | None = field(default=None, compare=False, repr=False)
    formula_position: tuple[int, int] | None = field(default=None, compare=False, repr=False)
    loader: EnvLoader | None = field(default=None, compare=False, repr=False)
    _cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    # ------------------------------------------------------------------ views
    def binding(self, ap: str) -> Binding:
        """The binding of ``ap`` (KeyError if the formula has no such AP)."""
        for b in self.bindings:
            if b.ap == ap:
                return b
        raise KeyError(ap)

    def binding_map(self) -> dict[str, str]:
        """AP -> label column of :meth:`load_env`'s environment, for :class:`Product`."""
        return {b.ap: b.env_label for b in self.bindings}

    def regions(self) -> dict[str, Region]:
        """The regions bound inline, by their label column name (``@ap``)."""
        return {b.env_label: b.region for b in self.bindings if b.region is not None}

    # ------------------------------------------------------------------ environment
    def load_env(self) -> LabelledEnv:
        """Load the environment (once), extended with the regions bound inline."""
        env = self._cache.get("env")
        if env is None:
            env = self._resolve_env()
            self.validate(env)
            regions = self.regions()
            if regions:
                env = WithRegions(env, regions)
            self._cache["env"] = env
        return env

    def _resolve_env(self) -> LabelledEnv:
        loader = self.loader or _default_loader
        line, column = self.env_position or (None, None)
        try:
            env = loader(self.env_ref, self.base_dir)
        except LtlsynthError as exc:
            raise SpecError(
                f"environment {self.env_ref!r} cannot be loaded: {exc}",
                source=self.source,
                line=line,
                column=column,
            ) from exc
        except Exception as exc:  # a user's factory may fail in any way
            raise SpecError(
                f"environment {self.env_ref!r} cannot be loaded: {type(exc).__name__}: {exc}",
                source=self.source,
                line=line,
                column=column,
            ) from exc
        if not isinstance(env, LabelledEnv):
            raise SpecError(
                f"environment {self.env_ref!r} is a {type(env).__name__}, not a LabelledEnv",
                source=self.source,
                line=line,
                column=column,
            )
        return env

    def validate(self, env: LabelledEnv | None = None) -> None:
        """Check every binding against the environment (loaded if not given).

        Refuses an implicit binding to a label the environment lacks, an explicit binding to
        an unknown label, and a region whose dimension is not the environment's.
        """
        if env is None:
            env = self._resolve_env()
        labels = tuple(env.label_names)
        have = ", ".join(labels) or "none"
        for b in self.bindings:

            def err(message: str, b: Binding = b) -> SpecError:
                return SpecError(message, source=self.source, line=b.line, column=b.column)

            if b.region is not None:
                if b.region.dim != env.state_dim:
                    raise err(
                        f"region of {b.ap!r} is {b.region.dim}-dimensional but the states of "
                        f"{self.env_ref!r} are {env.state_dim}-dimensional",
                    )
            elif b.label not in labels:
                if b.implicit:
                    raise err(
                        f"atomic proposition {b.ap!r} is not bound (no 'ap {b.ap} = ...' line) "
                        f"and environment {self.env_ref!r} has no label {b.ap!r} "
                        f"(its labels: {have})",
                    )
                hint = difflib.get_close_matches(str(b.label), labels, n=1)
                raise err(
                    f"environment {self.env_ref!r} has no label {b.label!r}"
                    + (f" (did you mean {hint[0]!r}?)" if hint else f" (its labels: {have})"),
                )

    # ------------------------------------------------------------------ products
    def automaton(self) -> Automaton:
        """The product-ready LDBA of the formula (translated once)."""
        aut = self._cache.get("automaton")
        if aut is None:
            aut = translate(self.formula, kind="ldba", generalised=False)
            self._cache["automaton"] = aut
        return aut

    def product(self, reward: RewardConfig | None = None) -> Product:
        """The on-the-fly product of the environment and the formula's LDBA."""
        if reward is None:
            reward = RewardConfig(random=self.options.random_reward)
        return Product(self.load_env(), self.automaton(), self.binding_map(), reward)

    # ------------------------------------------------------------------ editing, printing
    def with_options(self, **changes: Any) -> Spec:
        """A copy with some options replaced (checked like the file's own)."""
        opts = self.options
        for name, value in changes.items():
            if name not in OPTIONS:
                raise SpecError(f"unknown option {name!r}")
            opts = replace(opts, **{name: _check_option_value(name, value)})
        return replace(self, options=opts, _cache={})

    def to_text(self) -> str:
        """Print the spec in the file format; ``parse_spec(spec.to_text()) == spec``."""
        lines = [f"env {_quote_if_needed(self.env_ref, ENV_RE)}"]
        for b in self.bindings:
            if not b.implicit:
                lines.append(f"ap {_quote_if_needed(b.ap, NAME_RE)} = {_binding_text(b)}")
        for name, value in self.options.non_default().items():
            lines.append(f"option {name} = {format_value(value)}")
        lines.append("formula")
        lines.append(f"  {self.formula}")
        return "\n".join(lines) + "\n"


def build_product(spec: Spec, reward: RewardConfig | None = None) -> Product:
    """Load the spec's environment, translate its formula to an LDBA, return the product."""
    return spec.product(reward)


# ------------------------------------------------------------------------------ values
#: The largest seed (numpy and torch take 64-bit seeds) and the largest other integer option.
MAX_SEED = 2**63 - 1
MAX_INT_OPTION = 10**9


def _check_option_value(name: str, value: Any) -> Any:
    info = OPTIONS[name]
    if value is None:
        if info.optional:
            return None
        raise SpecError(f"option {name} must be {info.allowed}, not none")
    if info.kind is bool:
        if not isinstance(value, bool):
            raise SpecError(f"option {name} must be {info.allowed}, not {value!r}")
    elif info.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError(f"option {name} must be {info.allowed}, not {value!r}")
        cap = MAX_SEED if name == "seed" else MAX_INT_OPTION
        if value > cap:  # sizes and seeds the engines can hold (torch seeds are < 2^64)
            raise SpecError(f"option {name} must be {info.allowed} and at most {cap}, not {value}")
    else:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise SpecError(f"option {name} must be {info.allowed}, not {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise SpecError(f"option {name} must be {info.allowed}, not {value!r}")
    if not info.check(value):
        raise SpecError(f"option {name} must be {info.allowed}, not {value!r}")
    return value


def _parse_option_value(name: str, text: str) -> Any:
    """Read an option's value from its text (SpecError without position on failure)."""
    info = OPTIONS[name]
    word = text.strip()
    if not word:
        raise SpecError(f"option {name} needs a value ({info.allowed})")
    low = word.lower()
    if info.kind is bool:
        if low not in ("true", "false"):
            raise SpecError(f"option {name} must be {info.allowed}, not {word!r}")
        return low == "true"
    if low == "none" and info.optional:
        return None
    if info.kind is int:
        if (
            not re.fullmatch(r"[-+]?[0-9][0-9_]*", word)  # ASCII digits only: '١٢' is not 12
            or "__" in word
            or word.endswith("_")
            or len(word) > 40
        ):
            raise SpecError(f"option {name} must be {info.allowed}, not {word!r}")
        return _check_option_value(name, int(word))
    try:
        if not re.fullmatch(NUMBER_RE, word) or "_" in word:
            raise ValueError(word)
        value = float(word)
    except ValueError:
        raise SpecError(f"option {name} must be {info.allowed}, not {word!r}") from None
    return _check_option_value(name, value)


def _quote_if_needed(text: str, pattern: re.Pattern[str]) -> str:
    if pattern.fullmatch(text) and text not in KEYWORDS:
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _binding_text(b: Binding) -> str:
    if b.region is not None:
        return region_text(b.region)
    assert b.label is not None
    if LABEL_RE.fullmatch(b.label) and b.label not in RegionParser.SHAPES:
        return b.label
    return '"' + b.label.replace("\\", "\\\\").replace('"', '\\"') + '"'


# ------------------------------------------------------------------------------ parsing
def _ap_position(name: str, formula_lines: Sequence[tuple[int, int, str]]) -> tuple[int, int]:
    """Find where ``name`` first occurs as a proposition in the formula (best effort)."""
    quoted = '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'
    bare = re.compile(r"(?<![A-Za-z0-9_.\"])" + re.escape(name) + r"(?![A-Za-z0-9_.])")
    for number, offset, text in formula_lines:
        i = text.find(quoted)
        if i >= 0:
            return number, offset + i + 1
        m = bare.search(text)
        if m:
            return number, offset + m.start() + 1
    number, offset, _ = formula_lines[0]
    return number, offset + 1


def parse_spec(
    text: str,
    source: str = "<spec>",
    *,
    base_dir: str | os.PathLike[str] | None = None,
    resolve: bool = True,
    loader: EnvLoader | None = None,
) -> Spec:
    """Parse a spec from its text; with ``resolve``, load the environment and check bindings.

    ``base_dir`` is where a relative map path is looked up (default: the folder of
    ``source`` if that is a path, else the current folder).  ``loader`` replaces the
    registry's :func:`~ltlsynth.envs.registry.load_env` (for tests and embedding).
    """
    if not isinstance(text, str):
        raise SpecError(f"a spec must be text, not {type(text).__name__}", source=source)
    if base_dir is None and source and not source.startswith("<"):
        base_dir = str(Path(source).resolve().parent)
    raw_lines = text.splitlines()
    env_ref: str | None = None
    env_pos: tuple[int, int] | None = None
    explicit: dict[str, Binding] = {}
    ap_name_pos: dict[str, tuple[int, int]] = {}
    option_values: dict[str, Any] = {}
    formula_start: tuple[int, int] | None = None
    for idx, raw in enumerate(raw_lines):
        number = idx + 1
        line = HeaderLine(strip_comment(raw), raw, number, source)
        if line.at_end():
            continue
        kw_col = line.column()
        word = line.match(WORD_RE)
        if word is None or word not in KEYWORDS:
            shown = word if word is not None else line.text[line.pos]
            hint = difflib.get_close_matches(shown, KEYWORDS, n=1)
            raise line.error(
                f"unknown keyword {shown!r}: expected "
                + (f"{hint[0]!r}" if hint else "env, ap, option or formula"),
                kw_col,
            )
        if word == "formula":
            formula_start = (number, line.pos + 1)
            break
        if line.pos < len(line.text) and line.text[line.pos] not in " \t":
            raise line.error(f"expected a blank after {word!r}")
        if word == "env":
            col = line.column()
            if env_ref is not None:
                raise line.error(
                    f"a second env line (the first is on line {env_pos[0] if env_pos else '?'})",
                    kw_col,
                )
            if line.at_end():
                raise line.error(
                    "env needs a reference: a registry name, a .toml map path "
                    "or package.module:factory"
                )
            env_ref, _ = line.name(ENV_RE, "an environment reference")
            line.end()
            env_pos = (number, col)
        elif word == "ap":
            ap, ap_col = line.name(NAME_RE, "an atomic proposition name")
            if ap in explicit:
                first = ap_name_pos[ap][0]
                raise line.error(
                    f"atomic proposition {ap!r} is bound twice (first on line {first})", ap_col
                )
            line.expect("=", "'='")
            val_col = line.column()
            toks = line.tokens()
            if not toks:
                raise line.error(f"'ap {ap} =' needs a label or a region", val_col)
            value_text = line.text[val_col - 1 :].strip()
            if len(toks) == 1 and toks[0].kind in ("name", "str"):
                if toks[0].kind == "name" and toks[0].value in RegionParser.SHAPES:
                    RegionParser(toks, line).parse()  # raises: a shape needs its arguments
                if not toks[0].value:
                    raise line.error("empty label name", val_col)
                binding = Binding(
                    ap, label=toks[0].value, text=value_text, line=number, column=val_col
                )
            else:
                region = RegionParser(toks, line).parse()
                binding = Binding(ap, region=region, text=value_text, line=number, column=val_col)
            explicit[ap] = binding
            ap_name_pos[ap] = (number, ap_col)
        else:  # option
            name_col = line.column()
            name = line.match(WORD_RE)
            if name is None:
                raise line.error("expected an option name", name_col)
            if name not in OPTIONS:
                hint = difflib.get_close_matches(name, OPTIONS, n=1)
                raise line.error(
                    f"unknown option {name!r}"
                    + (
                        f" (did you mean {hint[0]!r}?)"
                        if hint
                        else f" (options: {', '.join(OPTIONS)})"
                    ),
                    name_col,
                )
            if name in option_values:
                raise line.error(f"option {name!r} is set twice", name_col)
            line.expect("=", "'='")
            val_col = line.column()
            try:
                option_values[name] = _parse_option_value(name, line.text[line.pos :])
            except SpecError as exc:
                raise line.error(exc.message, val_col) from None
    # ------------------------------------------------------------------ the formula
    if formula_start is None:
        raise SpecError(
            "no formula: the last section must start with the keyword 'formula'",
            source=source,
            line=len(raw_lines) + 1 if raw_lines else 1,
            column=1,
        )
    if env_ref is None or env_pos is None:
        raise SpecError(
            "no env line: name the environment with 'env NAME'",
            source=source,
            line=formula_start[0],
            column=1,
        )
    f_line, f_col = formula_start
    body = []
    formula_lines: list[tuple[int, int, str]] = []
    for j in range(f_line - 1, len(raw_lines)):
        stripped = strip_comment(raw_lines[j])
        if j == f_line - 1:
            stripped = " " * (f_col - 1) + stripped[f_col - 1 :]
        body.append(stripped)
        if stripped.strip():
            formula_lines.append((j + 1, 0, stripped))
    formula_text = "\n".join(body)
    if not formula_text.strip():
        raise SpecError(
            "the formula is empty", source=source, line=f_line, column=max(1, f_col - 7)
        )
    try:
        formula = parse(formula_text, source=source, line=f_line)
    except ParseError as exc:
        row = exc.line if exc.line is not None else f_line
        line_text = raw_lines[row - 1] if 0 < row <= len(raw_lines) else exc.text
        raise ParseError(
            exc.message, text=line_text, source=source, line=row, column=exc.column
        ) from None
    # ------------------------------------------------------------------ bindings
    aps = formula.aps()

    if len(aps) > MAX_APS:  # before anything widens guards to 2^|AP| bits
        raise SpecError(
            f"the formula has {len(aps)} atomic propositions; at most {MAX_APS} are supported",
            source=source,
            line=f_line,
            column=f_col,
        )
    for ap, (number, col) in ap_name_pos.items():
        if ap not in aps:
            raise SpecError(
                f"atomic proposition {ap!r} is bound but does not occur in the formula",
                source=source,
                line=number,
                column=col,
            )
    bindings = []
    for ap in sorted(aps):
        if ap in explicit:
            bindings.append(explicit[ap])
        else:
            number, col = _ap_position(ap, formula_lines)
            bindings.append(Binding(ap, label=ap, implicit=True, line=number, column=col))
    options = Options(**option_values)
    spec = Spec(
        formula=formula,
        formula_text=" ".join(formula_text.split()),
        env_ref=env_ref,
        bindings=tuple(bindings),
        options=options,
        source=source,
        text=text,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
        base_dir=None if base_dir is None else str(base_dir),
        env_position=env_pos,
        formula_position=formula_start,
        loader=loader,
    )
    if resolve:
        env = spec._resolve_env()
        spec.validate(env)
        regions = spec.regions()
        spec._cache["env"] = WithRegions(env, regions) if regions else env
    return spec


def find_spec_file(arg: str | os.PathLike[str]) -> str:
    """Return the path of the spec ``arg`` names: an existing file, else a bundled spec.

    ``mars_exp1`` (or ``mars_exp1.ltl``) names the bundled example spec when no file of
    that name exists, so ``ltlsynth run mars_exp1`` works from any folder; ``ltlsynth specs``
    lists the names.  SpecError when neither exists.
    """
    p = Path(arg)
    if p.is_file():
        return str(p)
    text = str(arg)
    if p.exists():
        raise SpecError(f"{text}: not a spec file (a folder or a special file)")
    if "/" in text or os.sep in text or not text:
        raise SpecError(f"{text}: no such spec file")

    res = bundled_spec(text)
    if not isinstance(res, Path):  # a zipped install: the bundled file has no path
        raise SpecError(f"{text}: the bundled spec is not a file on disk in this installation")
    return str(res)


def load_spec(
    path: str | os.PathLike[str], *, resolve: bool = True, loader: EnvLoader | None = None
) -> Spec:
    """Read and parse a ``.ltl`` spec file (see :func:`parse_spec`)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise SpecError(f"cannot read spec file: {exc.strerror or exc}", source=str(p)) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"spec file is not UTF-8 text (byte {exc.start})", source=str(p)) from None
    return parse_spec(
        text, source=str(p), base_dir=str(p.resolve().parent), resolve=resolve, loader=loader
    )


if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["--options-table"]:
        sys.exit("usage: python -m ltlsynth.spec --options-table")
    sys.stdout.write(options_table())
