"""Integrity of policy and checkpoint files: a content digest, and a check of every field.

A policy file (``policy.pt``) or checkpoint is a dict of tensors, numbers, strings, lists and
dicts (read with ``torch.load(weights_only=True)``, so it cannot run code).  Two layers make
a damaged or edited file fail with one clear line instead of loading wrong weights or
crashing later:

1. **Digest.**  :func:`seal` stores ``integrity = {"algorithm": "sha256", "digest": …}``: the
   SHA-256 of the canonical serialisation (:func:`canonical_digest`) of everything else in
   the dict — keys sorted, numbers in an exact text form, tensors as dtype, shape and raw
   little-endian bytes — so it does not depend on torch's zip layout or pickling details.
   :func:`verify` recomputes it on load.  It detects corruption and careless edits (a
   flipped byte, a truncated file, a changed field); it is not a signature: whoever can
   write the file can also recompute the digest, which is why layer 2 exists.
2. **Fields.**  :func:`validate_policy` and :func:`validate_checkpoint` check every field a
   loader reads: types, shapes, finiteness and ranges of the weights and input box, a
   non-empty action mask in every automaton state, a known kind of environment reference,
   the spec text hashing to its recorded SHA-256 and parsing, and (on request) its formula
   translating to the stored automaton.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
import struct
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ltlsynth.automata.plain import automaton_from_plain, automaton_to_plain
from ltlsynth.envs.maps import MAX_MAP_CHARS
from ltlsynth.envs.registry import list_envs
from ltlsynth.errors import LtlsynthError, PolicyError
from ltlsynth.spec import parse_spec
from ltlsynth.synth.correction import CellCorrection

__all__ = [
    "INTEGRITY_KEY",
    "canonical_digest",
    "describe_unreadable",
    "seal",
    "validate_checkpoint",
    "validate_policy",
    "verify",
]

INTEGRITY_KEY = "integrity"
_ALGORITHM = "sha256"


# ---------------------------------------------------------------------- canonical digest
def _feed(h: Any, x: Any, path: str) -> None:
    """Feed ``x`` to the hash in a canonical, type-tagged, length-prefixed form."""
    stack: list[tuple[Any, str]] = [(x, path)]
    while stack:  # iterative: a hostile file may nest deeply
        obj, where = stack.pop()
        if isinstance(obj, bool) or obj is None:
            h.update(b"b" + repr(obj).encode())
        elif isinstance(obj, int):
            text = str(obj).encode()
            h.update(b"i" + struct.pack("<Q", len(text)) + text)
        elif isinstance(obj, float):
            h.update(b"f" + obj.hex().encode() + b";")
        elif isinstance(obj, str):
            data = obj.encode("utf-8", "surrogatepass")
            h.update(b"s" + struct.pack("<Q", len(data)) + data)
        elif isinstance(obj, torch.Tensor):
            t = obj.detach().cpu().contiguous()
            meta = f"{t.dtype}|{tuple(t.shape)}".encode()
            if t.dtype == torch.bfloat16:  # numpy has no bfloat16: hash the raw 16-bit words
                t = t.view(torch.int16)
            data = t.numpy().tobytes()
            h.update(b"t" + struct.pack("<QQ", len(meta), len(data)) + meta + data)
        elif isinstance(obj, Mapping):
            keys = list(obj.keys())
            if any(not isinstance(k, str) for k in keys):
                raise PolicyError(f"field {where or '<root>'} has a key that is not a string")
            h.update(b"d" + struct.pack("<Q", len(keys)))
            for k in reversed(sorted(keys)):
                stack.append((obj[k], f"{where}.{k}" if where else k))
                stack.append((k, where))
        elif isinstance(obj, list | tuple):
            h.update(b"l" + struct.pack("<Q", len(obj)))
            stack.extend((v, f"{where}[{i}]") for i, v in reversed(list(enumerate(obj))))
        else:
            raise PolicyError(
                f"field {where or '<root>'} holds a {type(obj).__name__}, which a policy file "
                "cannot contain"
            )


def canonical_digest(d: Mapping[str, Any]) -> str:
    """The SHA-256 (hex) of ``d`` without its ``integrity`` field, canonically serialised."""
    h = hashlib.sha256()
    _feed(h, {k: v for k, v in d.items() if k != INTEGRITY_KEY}, "")
    return h.hexdigest()


def seal(d: Mapping[str, Any]) -> dict[str, Any]:
    """Return a copy of ``d`` with its ``integrity`` digest."""
    out = {k: v for k, v in d.items() if k != INTEGRITY_KEY}
    out[INTEGRITY_KEY] = {"algorithm": _ALGORITHM, "digest": canonical_digest(out)}
    return out


def verify(d: Mapping[str, Any], source: str) -> None:
    """Refuse ``d`` (PolicyError) unless its stored digest matches its content."""
    seal_ = d.get(INTEGRITY_KEY)
    if not isinstance(seal_, Mapping):
        raise PolicyError(
            f"{source}: no integrity digest (not written by this ltlsynth, or edited)"
        )
    if seal_.get("algorithm") != _ALGORITHM or not isinstance(seal_.get("digest"), str):
        raise PolicyError(f"{source}: unknown integrity digest {seal_.get('algorithm')!r}")
    actual = canonical_digest(d)
    if actual != seal_["digest"]:
        raise PolicyError(
            f"{source}: the file's content does not match its SHA-256 digest "
            "(it was damaged or edited after it was written)"
        )


# ---------------------------------------------------------------------- file checks
_ZIP_MAGIC = b"PK\x03\x04"


def describe_unreadable(path: Path) -> str | None:
    """Say in a few words why ``path`` is not a whole torch zip file, or None if it is one.

    Checked before ``torch.load`` so that an empty, truncated, text or damaged file gets a
    clear reason (torch's own errors are "OSError", "IndexError" or pages of text).
    """
    try:
        with path.open("rb") as fh:
            head = fh.read(4)
    except OSError as exc:
        return f"cannot read it: {exc.strerror or exc}"
    if not head:
        return "the file is empty"
    if head != _ZIP_MAGIC:
        if head[:1] == b"\x80":
            return "a bare pickle, not a torch zip archive; refused"
        return "not a torch zip archive: a text file, or damaged at the start"
    try:
        with zipfile.ZipFile(path) as z:
            why = archive_layout_problem(z, path)
            if why is not None:
                return why
            bad = z.testzip()  # reads only the stored bytes: the layout check bounds them
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        return f"a truncated or damaged zip archive ({' '.join(str(exc).split())[:80]})"
    except Exception as exc:
        return f"a damaged zip archive ({type(exc).__name__})"
    if bad is not None:
        return f"damaged: the CRC check of {bad!r} fails"
    return None


#: Limits on the entries of a policy or checkpoint archive (``torch.save``'s zip layout).
ARCHIVE_LIMITS: dict[str, int] = {
    "entries": 100_000,  # tensors (data/N) and the fixed entries
    "pickle_bytes": 64 << 20,  # data.pkl: the structure, strings and numbers
    "entry_bytes": 256 << 20,  # one tensor's storage
    "total_bytes": 1 << 30,  # all entries together
    "small_bytes": 4096,  # version, byteorder, serialization_id, ...
}
#: The fixed entries besides data.pkl and data/N (some torch versions leave some out).
_ARCHIVE_FIXED = frozenset(
    {"version", "byteorder", ".format_version", ".storage_alignment", ".data/serialization_id"}
)
_ENTRY_NAME = re.compile(r"data/(0|[1-9][0-9]{0,8})")
_LOCAL_HEADER = struct.Struct("<4sHHHHHIIIHH")


def archive_layout_problem(z: zipfile.ZipFile, path: Path) -> str | None:
    """Say why ``z`` is not an archive ``torch.save`` wrote, from its directory alone.

    Read before any entry is decompressed or unpickled: exactly the expected entries
    (``PREFIX/data.pkl``, ``PREFIX/data/0`` … ``data/N-1``, and the fixed ones), each
    stored uncompressed (as torch writes them, so that no entry inflates past its size),
    with a declared size within :data:`ARCHIVE_LIMITS` that equals its stored size, and
    the entries' bytes lying one after another inside the file without overlap (a zip
    bomb's many directory entries pointing at one huge entry are refused).
    """
    infos = z.infolist()
    if not infos:
        return "an empty zip archive"
    if len(infos) > ARCHIVE_LIMITS["entries"]:
        return f"more than {ARCHIVE_LIMITS['entries']} archive entries"
    prefix = infos[0].filename.split("/", 1)[0]
    names: set[str] = set()
    data_keys: list[int] = []
    for info in infos:
        head, sep, rest = info.filename.partition("/")
        if head != prefix or not sep or not rest:
            return f"an unexpected archive entry {info.filename[:80]!r}"
        if rest in names:
            return f"the archive entry {info.filename[:80]!r} appears twice"
        names.add(rest)
        if rest == "data.pkl":
            limit = ARCHIVE_LIMITS["pickle_bytes"]
        elif _ENTRY_NAME.fullmatch(rest):
            limit = ARCHIVE_LIMITS["entry_bytes"]
            data_keys.append(int(rest[5:]))
        elif rest in _ARCHIVE_FIXED:
            limit = ARCHIVE_LIMITS["small_bytes"]
        else:
            return f"an unexpected archive entry {info.filename[:80]!r}"
        if info.compress_type != zipfile.ZIP_STORED:
            return f"the archive entry {info.filename[:80]!r} is compressed (torch stores them)"
        if info.file_size != info.compress_size:
            return f"the archive entry {info.filename[:80]!r} declares two sizes"
        if info.file_size > limit:
            return f"the archive entry {info.filename[:80]!r} is larger than {limit} bytes"
    if sum(info.file_size for info in infos) > ARCHIVE_LIMITS["total_bytes"]:
        return f"the archive's entries hold more than {ARCHIVE_LIMITS['total_bytes']} bytes"
    if "data.pkl" not in names:
        return "no data.pkl in the archive"
    if sorted(data_keys) != list(range(len(data_keys))):
        return "the archive's tensor entries are not numbered 0, 1, 2, ..."
    size = path.stat().st_size
    spans: list[tuple[int, int, str]] = []
    with path.open("rb") as fh:
        for info in infos:
            fh.seek(info.header_offset)
            raw = fh.read(_LOCAL_HEADER.size)
            if len(raw) != _LOCAL_HEADER.size or raw[:4] != b"PK\x03\x04":
                return f"the archive entry {info.filename[:80]!r} has no local header"
            name_len, extra_len = _LOCAL_HEADER.unpack(raw)[-2:]
            start = info.header_offset
            end = start + _LOCAL_HEADER.size + name_len + extra_len + info.compress_size
            if info.flag_bits & 0x08:  # a data descriptor follows: at least 12 bytes
                end += 12
            spans.append((start, end, info.filename))
    spans.sort()
    for (_, end, name), (start, _, _) in itertools.pairwise(spans):
        if end > start:
            return f"the archive entry {name[:80]!r} overlaps the next one"
    if spans[-1][1] > size:
        return f"the archive entry {spans[-1][2][:80]!r} runs past the end of the file"
    return None


def unreferenced_storage(obj: Any, path: Path) -> str | None:
    """Say so when the archive holds tensor entries that the loaded content does not use.

    ``torch.load`` reads only the storages its pickle names, so an extra ``data/N`` entry
    would otherwise ride along unseen; here the loaded tensors' distinct storages must be
    exactly the archive's tensor entries, in number and in bytes.
    """
    seen: dict[int, int] = {}
    stack, steps = [obj], 0
    while stack:
        x = stack.pop()
        steps += 1
        if steps > 10_000_000:
            return "the content is too large to account for"
        if isinstance(x, torch.Tensor):
            st = x.untyped_storage()
            seen[st.data_ptr() if st.nbytes() else -len(seen) - 1] = st.nbytes()
        elif isinstance(x, Mapping):
            stack.extend(x.values())
        elif isinstance(x, list | tuple):
            stack.extend(x)
    with zipfile.ZipFile(path) as z:
        sizes = [
            i.file_size for i in z.infolist() if _ENTRY_NAME.fullmatch(i.filename.partition("/")[2])
        ]
    if len(sizes) != len(seen) or sum(sizes) != sum(seen.values()):
        return (
            f"the archive holds {len(sizes)} tensor entries ({sum(sizes)} bytes) but its "
            f"content uses {len(seen)} ({sum(seen.values())} bytes)"
        )
    return None


# ---------------------------------------------------------------------- field validators
def _fail(source: str, message: str) -> PolicyError:
    return PolicyError(f"{source}: malformed file: {message}")


def _tensor(x: Any, source: str, name: str, *, floating: bool = True) -> torch.Tensor:
    if not isinstance(x, torch.Tensor):
        raise _fail(source, f"{name} is a {type(x).__name__}, not a tensor")
    if floating:
        if not x.is_floating_point():
            raise _fail(source, f"{name} has dtype {x.dtype}, not a floating-point type")
        if not bool(torch.isfinite(x).all()):
            raise _fail(source, f"{name} holds NaN or infinite values")
    return x


def _int(x: Any, source: str, name: str, lo: int, hi: int) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or not lo <= x <= hi:
        raise _fail(source, f"{name} must be an integer in {lo}..{hi}, not {x!r}")
    return x


def _weights(nets: Any, arch: Mapping[str, Any], source: str, name: str) -> None:
    """Check the value model's tensors against its architecture, by ``architecture["kind"]``.

    ``qnets`` (LCNFQ's nets ``w1 b1 w2 b2``, plus input-scaling buffers), ``centroids`` (VQ:
    ``centroids [Q, C, n]``, ``sizes [Q]`` in ``0..C``, ``table [Q, C, A]``) and ``kernel``
    (FVI: ``support [Q, M, n]``, ``qvals [Q, M, A]``, a positive scalar ``bandwidth``).
    """
    if not isinstance(nets, Mapping) or not nets:
        raise _fail(source, f"{name} must be a non-empty dict of tensors")
    kind = arch.get("kind", "qnets")
    nq, ns, na = (arch.get(k) for k in ("num_q", "state_dim", "num_actions"))
    expected: dict[str, tuple[Any, ...]]
    floating: tuple[str, ...]
    if kind == "qnets":
        floating = ("w1", "b1", "w2", "b2")
        nh = arch.get("hidden")
        # the survival factorisation adds a death logit per action (QNets.combine)
        no = na * 2 if arch.get("survival", False) is True and isinstance(na, int) else na
        expected = {"w1": (nq, ns, nh), "b1": (nq, nh), "w2": (nq, nh, no), "b2": (nq, no)}
    elif kind == "centroids":
        floating = ("centroids", "table")
        cap = arch.get("capacity")
        expected = {"centroids": (nq, cap, ns), "sizes": (nq,), "table": (nq, cap, na)}
    else:  # "kernel" (validate_policy refuses other kinds first)
        floating = ("support", "qvals", "bandwidth")
        m = arch.get("points")
        expected = {"support": (nq, m, ns), "qvals": (nq, m, na), "bandwidth": ()}
    for k, v in nets.items():
        # The parameters must be finite; buffers (the input scaling) only tensors.
        _tensor(v, source, f"{name}[{k!r}]", floating=k in floating)
    missing = set(expected) - set(nets)
    if missing:
        raise _fail(source, f"{name} lacks {', '.join(sorted(missing))}")
    for k, shape in expected.items():
        if tuple(nets[k].shape) != shape:
            raise _fail(
                source,
                f"{name}[{k!r}] has shape {tuple(nets[k].shape)}, the architecture says {shape}",
            )
    if kind == "centroids":
        sizes = nets["sizes"]
        if sizes.dtype not in (torch.int64, torch.int32) or bool(
            ((sizes < 0) | (sizes > arch["capacity"])).any()
        ):
            raise _fail(source, f"{name}['sizes'] must be integers in 0..{arch['capacity']}")
    if kind == "kernel" and not float(nets["bandwidth"]) > 0:
        raise _fail(source, f"{name}['bandwidth'] must be positive")


def _env_ref(ref: Any, source: str) -> None:
    if not isinstance(ref, str) or not ref.strip():
        raise _fail(source, f"env must be a non-empty environment reference, not {ref!r}")
    if ref in {e.name for e in list_envs()} or ref.endswith(".toml"):
        return
    module, sep, attr = ref.partition(":")
    if sep and module and attr:
        return  # loading it needs --trust-env-module (checked by the registry)
    raise _fail(source, f"env {ref!r} is not a known environment (see 'ltlsynth env list')")


def _env_map(d: Mapping[str, Any], source: str) -> None:
    """A map environment's policy carries the map: text, its SHA-256, the path it came from."""
    ref = d.get("env")
    stored = d.get("env_map")
    if stored is None:
        if isinstance(ref, str) and ref.endswith(".toml"):
            raise _fail(
                source,
                f"env {ref!r} is a map file but the policy does not carry the map (written by "
                "an older ltlsynth): synthesise it again",
            )
        return
    if (
        not isinstance(stored, Mapping)
        or set(stored) != {"text", "sha256", "path"}
        or not all(isinstance(v, str) for v in stored.values())
    ):
        raise _fail(source, "env_map must be {'text', 'sha256', 'path'} of strings")
    if len(stored["text"]) > MAX_MAP_CHARS or len(stored["path"]) > 4096:
        raise _fail(source, "env_map's text or path is too long")
    if (
        hashlib.sha256(stored["text"].encode("utf-8", "surrogatepass")).hexdigest()
        != stored["sha256"]
    ):
        raise _fail(source, "the stored map does not hash to its recorded SHA-256")


def validate_policy(d: Mapping[str, Any], source: str, *, check_automaton: bool = True) -> None:
    """Check every field of a policy dict that :func:`~ltlsynth.policyfile.load_policy` reads.

    With ``check_automaton`` the spec's formula is translated again and must give the stored
    automaton (same states, initial states, edges, marks and jumps): a policy whose automaton
    was swapped would otherwise steer by a different property than its spec states.
    """
    arch = d.get("architecture")
    if not isinstance(arch, Mapping):
        raise _fail(source, "no 'architecture'")
    nq = _int(arch.get("num_q"), source, "architecture.num_q", 1, 1_000_000)
    ns = _int(arch.get("state_dim"), source, "architecture.state_dim", 1, 1_000_000)
    na = _int(arch.get("num_actions"), source, "architecture.num_actions", 1, 1_000_000)
    kind = arch.get("kind", "qnets")
    size_key = {"qnets": "hidden", "centroids": "capacity", "kernel": "points"}.get(kind)
    if size_key is None:
        raise _fail(source, f"unknown value model kind {kind!r} (qnets, centroids or kernel)")
    nh = _int(arch.get(size_key), source, f"architecture.{size_key}", 1, 1_000_000)
    if nq * max(ns, na) * nh > 500_000_000:
        raise _fail(source, "the value model's architecture is too large to load")
    if kind == "kernel":
        _int(arch.get("neighbours"), source, "architecture.neighbours", 1, nh)
    for key in ("low", "high") if kind == "qnets" else ():
        box = arch.get(key)
        if (
            not isinstance(box, list)
            or len(box) != ns
            or any(
                isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
                for v in box
            )
        ):
            raise _fail(
                source, f"architecture.{key} must be {ns} finite numbers (the nets' input box)"
            )
    if kind == "qnets" and any(lo > hi for lo, hi in zip(arch["low"], arch["high"], strict=True)):
        raise _fail(source, "architecture.low exceeds architecture.high")
    _weights(d.get("weights"), arch, source, "weights")
    mask = d.get("action_mask")
    if not isinstance(mask, torch.Tensor) or mask.dtype != torch.bool:
        raise _fail(source, "action_mask must be a boolean tensor")
    if tuple(mask.shape) != (nq, na):
        raise _fail(source, f"action_mask has shape {tuple(mask.shape)}, expected {(nq, na)}")
    empty = np.flatnonzero(~mask.numpy().any(axis=1))
    if empty.size:
        raise _fail(source, f"action_mask allows no action in automaton state {int(empty[0])}")
    nea = _int(d.get("num_env_actions"), source, "num_env_actions", 1, na)
    if "idle_rule" in d:
        rule = d["idle_rule"]
        if (
            not isinstance(rule, Mapping)
            or "action" not in rule
            or set(rule) - {"action", "stay_margin", "inward"}
        ):
            raise _fail(
                source,
                "idle_rule must be {'action': the env's idle action[, 'stay_margin': km]"
                "[, 'inward': true/false]}",
            )
        if "inward" in rule and not isinstance(rule["inward"], bool):
            raise _fail(source, "idle_rule.inward must be true or false")
        _int(rule["action"], source, "idle_rule.action", 0, nea - 1)
        if "stay_margin" in rule:
            m = rule["stay_margin"]
            if (
                isinstance(m, bool)
                or not isinstance(m, (int, float))
                or not (math.isfinite(m) and m >= 0)
            ):
                raise _fail(source, "idle_rule.stay_margin must be a finite number >= 0")
    if "correction" in d:
        CellCorrection.from_plain(
            d["correction"], state_dim=ns, num_q=nq, num_env_actions=nea, source=source
        )
    names = d.get("action_names", [])
    if not isinstance(names, list) or (names and len(names) != na):
        raise _fail(source, f"action_names must list the {na} actions")
    _env_ref(d.get("env"), source)
    _env_map(d, source)
    binding = d.get("binding")
    if not isinstance(binding, Mapping) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in binding.items()
    ):
        raise _fail(source, "binding must map AP names to label names")
    aut = d.get("automaton")
    if not isinstance(aut, Mapping):
        raise _fail(source, "no 'automaton'")
    if aut.get("num_states") != nq:
        raise _fail(
            source, f"the automaton has {aut.get('num_states')!r} states but the nets have {nq}"
        )
    spec = d.get("spec")
    if not isinstance(spec, Mapping):
        raise _fail(source, "no 'spec'")
    text, sha = spec.get("text", ""), spec.get("sha256", "")
    if not isinstance(text, str) or not isinstance(sha, str):
        raise _fail(source, "spec.text and spec.sha256 must be strings")
    if text:
        if hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest() != sha:
            raise _fail(source, "the spec text does not hash to the recorded spec SHA-256")
        _check_spec(text, aut, binding, source, check_automaton)


def _check_spec(
    text: str, aut: Mapping[str, Any], binding: Mapping[str, str], source: str, translate: bool
) -> None:
    try:
        spec = parse_spec(text, f"{source} (embedded spec)", resolve=False)
    except LtlsynthError as exc:
        raise _fail(source, f"the embedded spec does not parse: {exc.one_line()}") from None
    # The product binds the automaton's APs: those of the spec's formula that survive its
    # simplification (``F t & (u | !u)`` binds t only).
    aut_aps = aut.get("aps")
    kept = set(aut_aps) if isinstance(aut_aps, list) else set()
    spec_binding = {b.ap: b.env_label for b in spec.bindings if b.ap in kept}
    if dict(binding) != spec_binding:
        raise _fail(source, "the binding does not bind the APs of the spec's formula")
    if not translate:
        return
    try:
        stored = automaton_to_plain(automaton_from_plain(aut))
        fresh = automaton_to_plain(spec.automaton())
    except (LtlsynthError, KeyError, TypeError, ValueError) as exc:
        msg = exc.one_line() if isinstance(exc, LtlsynthError) else f"{type(exc).__name__}"
        raise _fail(source, f"the stored automaton cannot be checked: {msg}") from None
    keys = ("aps", "num_states", "initial", "num_sets", "jumps", "accepting_part")
    same = all(stored[k] == fresh[k] for k in keys) and sorted(
        map(repr, stored["edges"])
    ) == sorted(map(repr, fresh["edges"]))
    if not same:
        raise _fail(
            source,
            "the stored automaton is not the one the spec's formula translates to "
            "(edited, or written by a different translator: synthesise again)",
        )


def validate_checkpoint(d: Mapping[str, Any], source: str) -> None:
    """Check the trainer snapshot of a checkpoint (``--resume``) field by field."""
    tr = d.get("trainer")
    if not isinstance(tr, Mapping):
        raise _fail(source, "no 'trainer'")
    pol = d.get("policy")
    if not isinstance(pol, Mapping):
        raise _fail(source, "no 'policy'")
    validate_policy(pol, f"{source} (policy)", check_automaton=False)
    arch = pol["architecture"]
    _weights(tr.get("nets"), arch, source, "trainer.nets")
    _weights(tr.get("best_nets"), arch, source, "trainer.best_nets")
    if not isinstance(tr.get("config"), Mapping):
        raise _fail(source, "trainer.config must be a dict")
    for key in ("cycle", "best_cycle", "since_improvement", "perfect_cycles"):
        if key in tr or key != "perfect_cycles":
            _int(tr.get(key), source, f"trainer.{key}", -1 if key == "best_cycle" else 0, 10**9)
    for key in ("best_success", "seconds"):
        v = tr.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
            raise _fail(source, f"trainer.{key} must be a finite number >= 0, not {v!r}")
    if not isinstance(tr.get("history"), list) or not isinstance(tr.get("stop_reason"), str):
        raise _fail(source, "trainer.history must be a list and trainer.stop_reason a string")
    pool = tr.get("pool", [])
    if not isinstance(pool, list) or len(pool) > 64:
        raise _fail(source, "trainer.pool must be a list of at most 64 candidates")
    for i, entry in enumerate(pool):
        if not isinstance(entry, Mapping) or set(entry) - {"cycle", "nets", "correction"}:
            raise _fail(source, f"trainer.pool[{i}] must be {{'cycle', 'nets'[, 'correction']}}")
        _int(entry.get("cycle"), source, f"trainer.pool[{i}].cycle", 0, 10**9)
        _weights(entry.get("nets"), arch, source, f"trainer.pool[{i}].nets")
        if "correction" in entry:
            CellCorrection.from_plain(
                entry["correction"],
                state_dim=int(arch["state_dim"]),
                num_q=int(arch["num_q"]),
                num_env_actions=int(pol["num_env_actions"]),
                source=f"{source} (trainer.pool[{i}].correction)",
            )
    if not isinstance(tr.get("rng"), Mapping):
        raise _fail(source, "trainer.rng must be a dict (a numpy generator state)")
    ex = tr.get("experience")
    if not isinstance(ex, Mapping):
        raise _fail(source, "no trainer.experience")
    ns, nq, na = arch["state_dim"], arch["num_q"], arch["num_actions"]
    if ex.get("state_dim") != ns:
        raise _fail(source, f"trainer.experience.state_dim must be {ns}")
    cols: dict[str, torch.Tensor] = {}
    for key in ("s", "q", "a", "s2", "q2", "r", "done"):
        v = ex.get(key)
        if not isinstance(v, torch.Tensor):
            raise _fail(source, f"trainer.experience.{key} must be a tensor")
        cols[key] = v
    n = cols["s"].shape[0] if cols["s"].dim() else -1
    for key, shape in (("s", (n, ns)), ("s2", (n, ns)), ("q", (n,)), ("a", (n,))):
        if tuple(cols[key].shape) != shape:
            raise _fail(
                source,
                f"trainer.experience.{key} has shape {tuple(cols[key].shape)}, expected {shape}",
            )
    for key in ("q2", "r", "done"):
        if cols[key].shape[:1] != (n,):
            raise _fail(source, f"trainer.experience.{key} does not have {n} rows")
    for key in ("s", "s2", "r"):
        _tensor(cols[key], source, f"trainer.experience.{key}")
    for key, hi in (("q", nq - 1), ("a", na - 1), ("q2", nq - 1)):
        c = cols[key]
        if c.is_floating_point() or c.dtype == torch.bool:
            raise _fail(source, f"trainer.experience.{key} must hold integers")
        if n and (int(c.min()) < (-1 if key == "q2" else 0) or int(c.max()) > hi):
            raise _fail(source, f"trainer.experience.{key} holds values outside 0..{hi}")
