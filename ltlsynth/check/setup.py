"""What a check needs from a policy: its spec and product, rebuilt from the policy alone."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from ltlsynth.envs.maps import map_env_from_text
from ltlsynth.envs.registry import load_env, trust_env_module
from ltlsynth.errors import PolicyError, SpecError
from ltlsynth.product import Product, RewardConfig
from ltlsynth.spec import Spec, parse_spec
from ltlsynth.synth.policy import Policy

__all__ = ["CheckSetup", "map_on_disk_differs", "policy_env_loader", "policy_setup"]


class CheckSetup:
    """What a check needs from a policy: the spec, the product, the formula's APs."""

    def __init__(self, policy: Policy, spec: Spec, product: Product) -> None:
        self.policy = policy
        self.spec = spec
        self.product = product
        self.formula = spec.formula
        self.aps: tuple[str, ...] = tuple(sorted(spec.formula.aps()))
        binding = spec.binding_map()
        try:
            self.label_columns = product.env.label_index([binding[a] for a in self.aps])
        except KeyError as exc:
            raise SpecError(f"atomic proposition {exc} is bound to no label") from None


def policy_setup(policy: Policy, *, trust_env: bool = False) -> CheckSetup:
    """Rebuild the spec and the product a policy was trained on, from the policy file alone.

    The policy file is data from a stranger: its spec's environment reference is resolved
    only when it names a registered environment or a map file; a ``package.module:factory``
    reference would import code, so the registry refuses it unless its module is trusted
    (``--trust-env-module``, :func:`ltlsynth.envs.registry.trust_env_module`, or here
    ``trust_env``, which trusts the module the policy names).
    """
    if not policy.spec_text.strip():
        raise PolicyError("the policy file holds no spec text, so the check cannot rebuild it")
    source = policy.spec_path or "<spec of the policy>"
    # No file is looked up for the policy: a map environment is the map the policy carries.
    spec = parse_spec(
        policy.spec_text,
        source=source,
        base_dir=None,
        resolve=False,
        loader=policy_env_loader(policy),
    )
    ref = spec.env_ref
    if trust_env and ":" in ref and not ref.endswith(".toml"):
        trust_env_module(ref.partition(":")[0].strip())
    env = spec.load_env()
    if int(env.num_actions) != policy.num_env_actions:
        raise PolicyError(
            f"the policy has {policy.num_env_actions} environment actions but {ref!r} has "
            f"{env.num_actions}"
        )
    if int(env.state_dim) != policy.nets.state_dim:
        raise PolicyError(
            f"the policy's nets read {policy.nets.state_dim}-dimensional states but {ref!r} "
            f"has {env.state_dim}-dimensional ones"
        )
    product = Product(
        env,
        policy.automaton,
        dict(policy.binding),
        RewardConfig(random=spec.options.random_reward),
    )
    if product.num_actions != policy.num_actions:
        raise PolicyError("the policy's actions do not match its automaton's jumps")
    policy.bind(product)
    return CheckSetup(policy, spec, product)


def policy_env_loader(policy: Policy) -> Any:
    """The environment loader of a policy's spec: a ``.toml`` map is the policy's own copy."""

    def load(ref: str, base_dir: str | None) -> Any:
        if not ref.strip().endswith(".toml"):
            return load_env(ref, base_dir=None)
        if policy.env_map is None:
            raise PolicyError(
                f"env {ref!r} is a map file but the policy does not carry the map: synthesise "
                "it again"
            )
        env = map_env_from_text(
            policy.env_map["text"], source=f"{ref} (inside the policy)", ref=ref
        )
        env.source_text = policy.env_map["text"]
        return env

    return load


def map_on_disk_differs(policy: Policy) -> str | None:
    """Say so when the map file the policy was trained on now differs from its stored copy.

    Only the absolute path recorded at training is looked at (never the current folder);
    the check simulates the stored map either way.
    """
    stored = policy.env_map
    if not stored or not stored.get("path"):
        return None
    p = Path(stored["path"])
    try:
        if not p.is_file() or p.stat().st_size > 64 << 20:
            return None
        sha = hashlib.sha256(p.read_text(encoding="utf-8").encode("utf-8")).hexdigest()
    except (OSError, UnicodeDecodeError):
        return None
    if sha == stored.get("sha256"):
        return None
    return (
        f"The map file {str(p)!r} now differs from the map inside the policy (SHA-256 "
        f"{sha[:12]}… on disk, {str(stored.get('sha256'))[:12]}… in the policy); the check "
        "simulated the policy's own map."
    )
