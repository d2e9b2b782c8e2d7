"""The synthesised policy and its ``policy.pt`` dict (files: :mod:`ltlsynth.policyfile`).

A :class:`Policy` is the greedy policy of the LCNFQ nets on the product: in product state
``(s, q)`` it takes ``argmax_{a valid at q} B_q(s, a)``, where the actions are the env's
actions followed by the ε-jumps of the LDBA (so a policy decides *when* to jump, as in
LCNFQ, Def. 3.1).

The file is a ``dict`` that ``torch.load(path, weights_only=True)`` reads: tensors, numbers,
strings, lists and dicts only, so a policy file from a stranger cannot run code.  Keys:

``format`` ("ltlsynth-policy"), ``format_version`` (:data:`FORMAT_VERSION`), ``spec``
(``text``, ``sha256``, ``path``), ``automaton_hoa`` (HOA v1 text, for other tools),
``automaton`` (the exact automaton as plain lists, what :func:`load_policy` rebuilds from),
``env`` (the environment reference), ``binding`` (AP -> env label), ``action_names``,
``num_env_actions``, ``action_mask`` (``bool[Q, A]``), ``algorithm`` ("lcnfq", "vq" or
"fvi"; absent in older files: "lcnfq"), ``idle_rule`` (only when the choice follows the
idle rule: ``{"action": the env's idle action, "stay_margin": how near a label change it
does not idle on an accepting loop}``; older files have no margin, and their rule leaves
accepting loops to the fitted values), ``correction`` (only when the kept choice is
corrected: :meth:`~ltlsynth.synth.correction.CellCorrection.to_plain`),
``architecture`` (the value model's kind --
"qnets", "centroids" or "kernel", see :data:`MODELS` -- its shape and, for nets, the input
box), ``weights`` (name -> tensor), ``config`` (the algorithm's options),
``history`` (one dict per cycle), ``summary``, ``provenance`` (versions of ltlsynth, torch,
numpy, python; seed; UTC date), ``env_map`` (only for an environment read from a ``.toml``
map: ``{"text": the map file's text, "sha256": its SHA-256, "path": the file's absolute
path when it was read}``; the check simulates this map, never a file found on disk).

:func:`~ltlsynth.policyfile.load_policy` refuses anything else — a missing, truncated or
foreign file, a pickled object, a wrong format or version, missing or ill-typed keys — with
:class:`PolicyError`; it always loads with ``weights_only=True``, so nothing inside the file
is executed.
"""

from __future__ import annotations

import copy
import datetime as _dt
import hashlib
import math
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

import ltlsynth
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.hoa import write_hoa
from ltlsynth.automata.plain import automaton_from_plain, automaton_to_plain
from ltlsynth.errors import LtlsynthError, PolicyError
from ltlsynth.synth.baselines.vq import CentroidTable
from ltlsynth.synth.correction import CellCorrection
from ltlsynth.synth.idle import ClearanceMemo, FiniteGrid, IdleRule
from ltlsynth.synth.protocol import ProductLike
from ltlsynth.synth.qnets import QNets, masked_values

__all__ = [
    "CHECKPOINT_FORMAT",
    "FORMAT",
    "FORMAT_VERSION",
    "Policy",
    "automaton_from_plain",
    "automaton_to_plain",
    "check_header",
    "map_record",
    "plain",
    "policy_from_nets",
]

FORMAT = "ltlsynth-policy"
CHECKPOINT_FORMAT = "ltlsynth-checkpoint"
FORMAT_VERSION = 1


def _models() -> dict[str, Any]:
    from ltlsynth.synth.baselines.fvi import KernelQ

    return {"centroids": CentroidTable, "kernel": KernelQ}


#: The value models a policy file may hold, by ``architecture["kind"]``: "qnets" (LCNFQ's
#: nets, :class:`QNets`), "centroids" (VQ's table) and "kernel" (FVI's regressor).
MODELS = ("qnets", "centroids", "kernel")


@dataclass
class Policy:
    """The greedy policy of a value model, with everything needed to rerun and audit it.

    ``nets`` maps ``(s [N, n], q [N])`` to action values ``[N, A]``: LCNFQ's :class:`QNets`,
    or a baseline's model (``algorithm`` "vq": a centroid table, "fvi": a kernel regressor).
    """

    nets: torch.nn.Module
    automaton: Automaton
    action_mask: np.ndarray
    num_env_actions: int
    action_names: tuple[str, ...] = ()
    env_ref: str = ""
    binding: Mapping[str, str] = field(default_factory=dict)
    spec_text: str = ""
    spec_sha256: str = ""
    spec_path: str = ""
    config: dict[str, Any] = field(default_factory=dict)
    history: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    algorithm: str = "lcnfq"
    #: The env's idle action when the choice follows the idle rule
    #: (:mod:`ltlsynth.synth.idle`, LCNFQ's ``idle_choice``); None: the plain greedy choice.
    #: A policy with the rule reads the env's labels, so it must be :meth:`bind`-ed to its
    #: product before it acts.
    idle_action: int | None = None
    #: With the idle rule: its stay margin (:func:`ltlsynth.synth.idle.stay_margin`), within
    #: which of a label change the choice does not take the idle action on an accepting
    #: loop; None: the rule leaves accepting loops to the fitted values.
    idle_stay_margin: float | None = None
    #: With the idle rule's stay margin: whether within it the rule takes the inward step
    #: (:mod:`ltlsynth.synth.idle`); files written before it have none (False).
    idle_inward: bool = False
    #: The local correction of the choice (:mod:`ltlsynth.synth.correction`) when the kept
    #: candidate was the corrected one; None: the nets' own values.
    correction: CellCorrection | None = None
    #: The map the policy was trained on, when its environment is a ``.toml`` map:
    #: ``{"text", "sha256", "path"}`` (see the module docstring); None otherwise.
    env_map: Mapping[str, str] | None = None

    def __post_init__(self) -> None:
        self.action_mask = np.asarray(self.action_mask, dtype=bool)
        self._mask_t = torch.as_tensor(self.action_mask)
        self._idle: IdleRule | None = None
        self._finite_grid: FiniteGrid | None = None  # _finite_rows's bound, once known
        self._finite_known = False
        if self.idle_action is not None and not 0 <= self.idle_action < self.num_env_actions:
            raise PolicyError(
                f"the idle action {self.idle_action} is not one of the policy's "
                f"{self.num_env_actions} environment actions"
            )
        m = self.idle_stay_margin
        if m is not None and (self.idle_action is None or not (math.isfinite(m) and m >= 0)):
            raise PolicyError(
                f"the idle rule's stay margin must be a finite number >= 0 with an idle "
                f"action, got {m!r}"
            )
        if self.idle_inward and m is None:
            raise PolicyError("the idle rule's inward step needs a stay margin")

    def bind(self, product: ProductLike) -> Policy:
        """Attach the product the policy acts in (needed by the idle rule); return ``self``.

        :class:`PolicyError` when the product's env declares another idle action than the
        one the policy's rule was trained with.
        """
        if self.idle_action is not None:
            declared = product.env.idle_action
            if declared != self.idle_action:
                raise PolicyError(
                    f"the policy's choice rules the idle action {self.idle_action}, but its "
                    f"environment declares {'none' if declared is None else declared}"
                )
            try:
                self._idle = IdleRule(
                    product,
                    self.idle_action,
                    stay_margin=self.idle_stay_margin,
                    inward=self.idle_inward,
                )
            except ValueError as exc:
                raise PolicyError(
                    f"the policy's idle rule does not fit its product: {exc}"
                ) from exc
        return self

    @property
    def num_actions(self) -> int:
        """Env actions plus jump actions."""
        return int(self.action_mask.shape[1])

    def values(self, states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        """``B_q(s, ·)`` for each row, ``float[N, num_actions]`` (invalid actions: -inf)."""
        qs = np.asarray(qs, dtype=np.int64)
        num_q = int(self.action_mask.shape[0])
        if qs.size and (qs.min() < 0 or qs.max() >= num_q):
            raise PolicyError(f"automaton state out of range 0..{num_q - 1}")
        dev = next(iter(self.nets.buffers())).device
        with torch.inference_mode():
            st = torch.as_tensor(np.asarray(states), dtype=torch.float32, device=dev)
            qt = torch.as_tensor(qs, device=dev)
            # QNets: each net on its own rows only, the dense forward's floats bit for bit
            # (QNets.forward_grouped; tests/test_packing.py)
            nets = self.nets
            raw = nets.forward_grouped(st, qt) if isinstance(nets, QNets) else nets(st, qt)
            vals = masked_values(raw, self._mask_t.to(dev)[qt])
        return vals.cpu().double().numpy()

    def act(
        self,
        states: np.ndarray,
        qs: np.ndarray,
        letters: np.ndarray | None = None,
        runs: np.ndarray | None = None,
        memo: ClearanceMemo | None = None,
    ) -> np.ndarray:
        """The greedy actions ``int64[N]`` for env states ``[N, n]`` at automaton states ``[N]``.

        Dead runs (``q = -1``) get action 0; the product ignores it.  ``letters`` (the
        automaton letter of each row's state, :meth:`Product.labels_to_valuation`), when the
        caller has them, spares the idle rule its own labelling of the states; ``memo``
        (:meth:`choice_memo`) and ``runs`` (the rows' run numbers in it) let a simulation
        carry the idle rule's clearance from step to step.  Neither changes an action.
        """
        qs = np.asarray(qs, dtype=np.int64)
        out = np.zeros(qs.shape[0], dtype=np.int64)
        live = qs >= 0
        if not live.any():
            return out
        every = bool(live.all())
        st = np.asarray(states) if every else np.asarray(states)[live]
        ql = qs if every else qs[live]
        lt = None if letters is None else (letters if every else np.asarray(letters)[live])
        rn = None if runs is None else (runs if every else np.asarray(runs)[live])
        if self.idle_action is not None and self._idle is None:
            raise PolicyError(
                "this policy's choice reads its environment's labels (the idle rule): "
                "bind it to its product first (Policy.bind)"
            )
        settled = self._settled_idle(st, ql, lt, rn, memo)
        if settled is not None:
            stays, known = settled
            choice = np.full(ql.shape[0], self.idle_action, dtype=np.int64)
            rest = np.flatnonzero(~stays)
            if rest.size:
                choice[rest] = self._greedy(
                    st[rest],
                    ql[rest],
                    None if lt is None else lt[rest],
                    None if rn is None else rn[rest],
                    memo,
                    known[rest],
                )
        else:
            choice = self._greedy(st, ql, lt, rn, memo, None)
        if every:
            return choice
        out[live] = choice
        return out

    def _greedy(
        self,
        st: np.ndarray,
        ql: np.ndarray,
        lt: np.ndarray | None,
        rn: np.ndarray | None,
        memo: ClearanceMemo | None,
        known: np.ndarray | None,
    ) -> np.ndarray:
        """The greedy choice on live rows: the values, the correction, the idle rule."""
        vals = self.values(st, ql)
        if self.correction is not None:
            vals = self.correction.apply(torch.as_tensor(vals), st, ql).numpy()
        if self._idle is not None:
            vals = self._idle.apply(
                torch.as_tensor(vals), st, ql, letters=lt, runs=rn, memo=memo, known=known
            ).numpy()
        return np.argmax(vals, axis=1).astype(np.int64, copy=False)

    def _settled_idle(
        self,
        st: np.ndarray,
        ql: np.ndarray,
        lt: np.ndarray | None,
        rn: np.ndarray | None,
        memo: ClearanceMemo | None,
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The live rows whose choice the idle rule settles without the nets, and the codes
        it has read (:meth:`IdleRule.settle`); None when it cannot settle any."""
        idle = self._idle
        if idle is None or not idle.stay_margin or lt is None:
            return None
        return idle.settle(st, ql, lt, rn, memo, self.action_mask, self._finite_rows)

    def _finite_rows(self, st: np.ndarray, ql: np.ndarray) -> np.ndarray:
        """``bool[N]``: rows where the nets surely output finite values (no ``+inf``, no NaN).

        By :class:`FiniteGrid` (None for value models it cannot bound: then no row).
        """
        if not self._finite_known:
            idle = self._idle
            self._finite_grid = FiniteGrid.of(self.nets, None if idle is None else idle.best_q)
            self._finite_known = True
        grid = self._finite_grid
        if grid is None:
            return np.zeros(ql.shape[0], dtype=bool)
        return grid.finite(st, ql)

    def choice_memo(self, n: int) -> ClearanceMemo | None:
        """A memo for :meth:`act` over ``n`` runs of one simulation (None: nothing to carry)."""
        idle = self._idle
        if idle is None or not idle.stay_margin or idle._clearance is None:
            return None
        return ClearanceMemo(n, int(idle._probes.shape[1]))

    def act_one(self, state: np.ndarray, q: int) -> int:
        """The greedy action in one product state."""
        return int(self.act(np.asarray(state, dtype=np.float64).reshape(1, -1), np.array([q]))[0])

    def __call__(self, states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        return self.act(states, qs)

    def _idle_rule_plain(self) -> dict[str, Any]:
        rule: dict[str, Any] = {"action": self.idle_action}
        if self.idle_stay_margin is not None:
            rule["stay_margin"] = float(self.idle_stay_margin)
        if self.idle_inward:
            rule["inward"] = True
        return rule

    def to_dict(self) -> dict[str, Any]:
        """The ``policy.pt`` dict (see the module docstring)."""
        if isinstance(self.nets, QNets):
            lo, hi = self.nets.input_box()
            arch: dict[str, Any] = {
                "kind": "qnets",
                **self.nets.config(),
                "low": [float(x) for x in lo],
                "high": [float(x) for x in hi],
            }
        else:
            arch = dict(self.nets.config())  # type: ignore[operator]
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "spec": {"text": self.spec_text, "sha256": self.spec_sha256, "path": self.spec_path},
            "automaton_hoa": _hoa_text(self.automaton),
            "automaton": automaton_to_plain(self.automaton),
            "env": self.env_ref,
            "binding": dict(self.binding),
            "action_names": list(self.action_names),
            "num_env_actions": int(self.num_env_actions),
            "action_mask": torch.as_tensor(self.action_mask.copy()),
            "algorithm": self.algorithm,
            **({} if self.idle_action is None else {"idle_rule": self._idle_rule_plain()}),
            **({} if self.correction is None else {"correction": self.correction.to_plain()}),
            **({} if self.env_map is None else {"env_map": dict(self.env_map)}),
            "architecture": arch,
            "weights": {k: v.detach().cpu().clone() for k, v in self.nets.state_dict().items()},
            "config": plain(self.config),
            "history": plain(self.history),
            "summary": plain(self.summary),
            "provenance": plain(self.provenance),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "<policy>") -> Policy:
        """Rebuild a policy from its file dict; :class:`PolicyError` if anything is off."""
        check_header(d, FORMAT, source)
        try:
            arch = _get(d, "architecture", dict, source)
            kind = str(arch.get("kind", "qnets"))
            if kind not in MODELS:
                raise PolicyError(f"{source}: unknown value model kind {kind!r}")
            nets: torch.nn.Module
            if kind == "qnets":
                nets = QNets(
                    int(arch["num_q"]),
                    int(arch["state_dim"]),
                    int(arch["num_actions"]),
                    int(arch["hidden"]),
                    activation=str(arch["activation"]),
                    value_map=str(arch.get("value_map", "identity")),
                    value_offset=float(arch.get("value_offset", 1.0)),
                    survival=bool(arch.get("survival", False)),
                    low=np.asarray(arch["low"], dtype=np.float64),
                    high=np.asarray(arch["high"], dtype=np.float64),
                )
            else:
                nets = _models()[kind].from_config(arch)
            weights = _get(d, "weights", dict, source)
            if any(not isinstance(v, torch.Tensor) for v in weights.values()):
                raise PolicyError(f"{source}: weights must be tensors")
            nets.load_state_dict(weights)
            algorithm = str(d.get("algorithm", "lcnfq"))
            if algorithm not in ("lcnfq", "vq", "fvi"):
                raise PolicyError(f"{source}: unknown algorithm {algorithm!r}")
            automaton = automaton_from_plain(_get(d, "automaton", dict, source))
            mask = _get(d, "action_mask", torch.Tensor, source).numpy().astype(bool)
            shape = (int(arch["num_q"]), int(arch["num_actions"]))
            if mask.shape != shape or automaton.num_states != shape[0]:
                raise PolicyError(f"{source}: action mask, automaton and nets disagree in shape")
            spec = _get(d, "spec", dict, source)
            idle_action, stay_margin, inward = None, None, False
            if "idle_rule" in d:
                rule = _get(d, "idle_rule", dict, source)
                act = rule.get("action")
                if isinstance(act, bool) or not isinstance(act, int):
                    raise PolicyError(f"{source}: the idle rule's action must be an integer")
                idle_action = int(act)
                if "stay_margin" in rule:
                    m = rule["stay_margin"]
                    if isinstance(m, bool) or not isinstance(m, (int, float)):
                        raise PolicyError(f"{source}: the idle rule's stay margin must be a number")
                    stay_margin = float(m)
                inward = rule.get("inward", False)
                if not isinstance(inward, bool):
                    raise PolicyError(
                        f"{source}: the idle rule's inward flag must be true or false"
                    )
            correction = None
            if "correction" in d:
                correction = CellCorrection.from_plain(
                    d["correction"],
                    state_dim=int(arch["state_dim"]),
                    num_q=int(arch["num_q"]),
                    num_env_actions=int(d["num_env_actions"]),
                    source=source,
                )
            return cls(
                nets=nets,
                automaton=automaton,
                action_mask=mask,
                num_env_actions=int(d["num_env_actions"]),
                action_names=tuple(str(a) for a in d.get("action_names", [])),
                env_ref=str(_get(d, "env", str, source)),
                binding={str(k): str(v) for k, v in _get(d, "binding", dict, source).items()},
                spec_text=str(spec.get("text", "")),
                spec_sha256=str(spec.get("sha256", "")),
                spec_path=str(spec.get("path", "")),
                config=dict(_get(d, "config", dict, source)),
                history=[dict(h) for h in _get(d, "history", list, source)],
                summary=dict(d.get("summary", {})),
                provenance=dict(_get(d, "provenance", dict, source)),
                algorithm=algorithm,
                idle_action=idle_action,
                idle_stay_margin=stay_margin,
                idle_inward=inward,
                correction=correction,
                env_map=(
                    {str(k): str(v) for k, v in _get(d, "env_map", dict, source).items()}
                    if "env_map" in d
                    else None
                ),
            )
        except PolicyError:
            raise
        except (LtlsynthError, KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise PolicyError(f"{source}: malformed policy file ({exc})") from None


def policy_from_nets(
    nets: torch.nn.Module,
    product: ProductLike,
    *,
    config: Mapping[str, Any] | None = None,
    history: list[dict[str, Any]] | None = None,
    summary: Mapping[str, Any] | None = None,
    spec_text: str = "",
    spec_sha256: str = "",
    spec_path: str = "",
    env_ref: str | None = None,
    seed: int = 0,
    algorithm: str = "lcnfq",
    idle_rule: bool = False,
    correction: CellCorrection | None = None,
    stay_margin: float | None = None,
    inward: bool = False,
) -> Policy:
    """Wrap a trained value model for ``product`` as a Policy (``algorithm``: who made it).

    With ``idle_rule`` (and an env that declares an idle action) the policy chooses by the
    idle rule (:mod:`ltlsynth.synth.idle`), with ``stay_margin`` on accepting loops and, with
    ``inward``, the inward step within it; it comes bound to ``product``.
    """
    mask = np.asarray(product.action_mask(np.arange(product.num_q)), dtype=bool)
    env = product.env
    jumps = [f"jump{i}" for i in range(product.num_actions - product.num_env_actions)]
    return Policy(
        nets=copy.deepcopy(nets).cpu(),
        automaton=product.automaton,
        action_mask=mask,
        num_env_actions=int(product.num_env_actions),
        action_names=(*tuple(env.actions), *jumps),
        env_ref=str(env_ref if env_ref is not None else getattr(env, "ref", "")),
        binding=dict(product.binding),
        spec_text=spec_text,
        spec_sha256=spec_sha256,
        spec_path=spec_path,
        config=dict(config or {}),
        history=list(history or []),
        summary=dict(summary or {}),
        provenance=provenance(seed),
        algorithm=algorithm,
        idle_action=env.idle_action if idle_rule else None,
        idle_stay_margin=stay_margin if idle_rule and env.idle_action is not None else None,
        idle_inward=bool(
            inward and idle_rule and env.idle_action is not None and stay_margin is not None
        ),
        correction=correction,
        env_map=map_record(env),
    ).bind(product)


def plain(x: Any) -> Any:
    """Convert to what ``weights_only`` loading accepts: dicts, lists, str, int, float, bool, None.

    numpy scalars become Python numbers, tuples and numpy arrays become lists; tensors stay.
    """
    if isinstance(x, Mapping):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if x is None or isinstance(x, str | int | float | bool | torch.Tensor):
        return x
    return str(x)


def map_record(env: Any) -> dict[str, str] | None:
    """The ``env_map`` of an environment read from a map file (through any wrappers)."""
    seen = 0
    while env is not None and seen < 16:
        text = getattr(env, "source_text", "")
        if isinstance(text, str) and text:
            return {
                "text": text,
                "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
                "path": str(getattr(env, "source_path", "")),
            }
        env, seen = getattr(env, "env", None), seen + 1
    return None


def _hoa_text(a: Automaton) -> str:
    try:
        return str(write_hoa(a))
    except LtlsynthError:
        return ""


def provenance(seed: int) -> dict[str, Any]:
    """Versions of ltlsynth, torch, numpy and python, the seed and the UTC date."""
    return {
        "ltlsynth": ltlsynth.__version__,
        "torch": str(torch.__version__),
        "numpy": np.__version__,
        "python": platform.python_version(),
        "seed": int(seed),
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def check_header(d: Mapping[str, Any], fmt: str, source: str) -> None:
    got = d.get("format")
    if got != fmt:
        raise PolicyError(f"{source}: not an {fmt} file (format field: {got!r})")
    ver = d.get("format_version")
    if ver != FORMAT_VERSION:
        raise PolicyError(
            f"{source}: format version {ver!r} is not supported (this ltlsynth reads "
            f"version {FORMAT_VERSION})"
        )


def _get(d: Mapping[str, Any], key: str, typ: type, source: str) -> Any:
    if key not in d:
        raise PolicyError(f"{source}: malformed policy file (no {key!r})")
    v = d[key]
    if not isinstance(v, typ):
        raise PolicyError(f"{source}: malformed policy file ({key!r} is a {type(v).__name__})")
    return v
