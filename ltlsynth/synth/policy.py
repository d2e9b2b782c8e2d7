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
numpy, python; seed; UTC date).

:func:`~ltlsynth.policyfile.load_policy` refuses anything else — a missing, truncated or
foreign file, a pickled object, a wrong format or version, missing or ill-typed keys — with
:class:`PolicyError`; it always loads with ``weights_only=True``, so nothing inside the file
is executed.
"""

from __future__ import annotations

import datetime as _dt
import math
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.errors import LtlsynthError, PolicyError
from ltlsynth.synth.correction import CellCorrection
from ltlsynth.synth.idle import IdleRule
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
    "plain",
    "policy_from_nets",
]

FORMAT = "ltlsynth-policy"
CHECKPOINT_FORMAT = "ltlsynth-checkpoint"
FORMAT_VERSION = 1


def _models() -> dict[str, Any]:
    from ltlsynth.synth.baselines.fvi import KernelQ
    from ltlsynth.synth.baselines.vq import CentroidTable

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
    #: The local correction of the choice (:mod:`ltlsynth.synth.correction`) when the kept
    #: candidate was the corrected one; None: the nets' own values.
    correction: CellCorrection | None = None

    def __post_init__(self) -> None:
        self.action_mask = np.asarray(self.action_mask, dtype=bool)
        self._mask_t = torch.as_tensor(self.action_mask)
        self._idle: IdleRule | None = None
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
            self._idle = IdleRule(product, self.idle_action, stay_margin=self.idle_stay_margin)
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
        with torch.no_grad():
            st = torch.as_tensor(np.asarray(states), dtype=torch.float32, device=dev)
            qt = torch.as_tensor(qs, device=dev)
            vals = masked_values(self.nets(st, qt), self._mask_t.to(dev)[qt])
        return vals.cpu().double().numpy()

    def act(self, states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        """The greedy actions ``int64[N]`` for env states ``[N, n]`` at automaton states ``[N]``.

        Dead runs (``q = -1``) get action 0; the product ignores it.
        """
        qs = np.asarray(qs, dtype=np.int64)
        out = np.zeros(qs.shape[0], dtype=np.int64)
        live = qs >= 0
        if not live.any():
            return out
        st, ql = np.asarray(states)[live], qs[live]
        vals = self.values(st, ql)
        if self.correction is not None:
            vals = self.correction.apply(torch.as_tensor(vals), st, ql).numpy()
        if self.idle_action is not None:
            if self._idle is None:
                raise PolicyError(
                    "this policy's choice reads its environment's labels (the idle rule): "
                    "bind it to its product first (Policy.bind)"
                )
            vals = self._idle.apply(torch.as_tensor(vals), st, ql).numpy()
        out[live] = np.argmax(vals, axis=1)
        return out

    def act_one(self, state: np.ndarray, q: int) -> int:
        """The greedy action in one product state."""
        return int(self.act(np.asarray(state, dtype=np.float64).reshape(1, -1), np.array([q]))[0])

    def __call__(self, states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        return self.act(states, qs)

    def _idle_rule_plain(self) -> dict[str, Any]:
        rule: dict[str, Any] = {"action": self.idle_action}
        if self.idle_stay_margin is not None:
            rule["stay_margin"] = float(self.idle_stay_margin)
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
            idle_action, stay_margin = None, None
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
                correction=correction,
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
) -> Policy:
    """Wrap a trained value model for ``product`` as a Policy (``algorithm``: who made it).

    With ``idle_rule`` (and an env that declares an idle action) the policy chooses by the
    idle rule (:mod:`ltlsynth.synth.idle`), with ``stay_margin`` on accepting loops; it comes
    bound to ``product``.
    """
    import copy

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
        correction=correction,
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


# ---------------------------------------------------------------------- automaton as plain data
def automaton_to_plain(a: Automaton) -> dict[str, Any]:
    """The automaton as lists/strings/ints (guards as hex strings: they can exceed 64 bits)."""
    return {
        "aps": list(a.aps),
        "num_states": a.num_states,
        "initial": list(a.initial),
        "edges": [[e.src, format(e.guard, "x"), e.dst, sorted(e.marks)] for e in a.edges],
        "num_sets": a.num_sets,
        "jumps": [list(j) for j in a.jumps],
        "accepting_part": None if a.accepting_part is None else sorted(a.accepting_part),
        "state_based": a.state_based,
        "state_names": None if a.state_names is None else list(a.state_names),
        "name": a.name,
    }


def automaton_from_plain(d: Mapping[str, Any]) -> Automaton:
    """Inverse of :func:`automaton_to_plain`."""
    acc = d.get("accepting_part")
    names = d.get("state_names")
    return Automaton(
        aps=tuple(str(x) for x in d["aps"]),
        num_states=int(d["num_states"]),
        initial=tuple(int(x) for x in d["initial"]),
        edges=tuple(
            Edge(int(s), int(str(g), 16), int(t), frozenset(int(m) for m in mk))
            for s, g, t, mk in d["edges"]
        ),
        num_sets=int(d["num_sets"]),
        jumps=tuple((int(s), int(t)) for s, t in d["jumps"]),
        accepting_part=None if acc is None else frozenset(int(x) for x in acc),
        state_based=bool(d.get("state_based", False)),
        state_names=None if names is None else tuple(str(x) for x in names),
        name=str(d.get("name", "")),
    )


def _hoa_text(a: Automaton) -> str:
    try:
        from ltlsynth.automata.hoa import write_hoa
    except ImportError:  # the HOA writer is optional for the file; the plain form is exact
        return ""
    try:
        return str(write_hoa(a))
    except LtlsynthError:
        return ""


def provenance(seed: int) -> dict[str, Any]:
    """Versions of ltlsynth, torch, numpy and python, the seed and the UTC date."""
    import ltlsynth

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
