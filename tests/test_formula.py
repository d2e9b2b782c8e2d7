"""The formula AST: interning, structural equality and hashing, immutability, pickling."""

import copy
import pickle
import subprocess
import sys

import pytest

from ltlsynth.ltl.formula import FALSE, TRUE, And, Ap, F, G, Implies, Not, Or, U, X

a, b, c = Ap("a"), Ap("b"), Ap("c")


def test_interning_makes_equal_formulas_identical() -> None:
    assert G(Implies(a, F(b))) is G(Implies(Ap("a"), F(Ap("b"))))
    assert U(a, b) is not U(b, a)
    assert U(a, b) != U(b, a)


def test_nary_flattening_and_trivial_cases() -> None:
    assert And(a, And(b, c)) is And(a, b, c)
    assert And(And(a, b), c).args == (a, b, c)
    assert Or(a) is a
    assert And() is TRUE and Or() is FALSE
    # only flattening: no reordering, no deduplication, no constant folding
    assert And(b, a) != And(a, b)
    assert And(a, a).args == (a, a)
    assert And(a, TRUE).args == (a, TRUE)
    # And inside Or is not flattened into the Or
    assert Or(a, And(b, c)).args == (a, And(b, c))


def test_immutability() -> None:
    f = U(a, b)
    with pytest.raises(AttributeError):
        f.left = b  # type: ignore[misc]
    with pytest.raises(AttributeError):
        del f.right  # type: ignore[misc]


def test_pickle_and_copy_preserve_identity() -> None:
    f = G(Or(Not(a), X(F(And(b, c)))))
    assert pickle.loads(pickle.dumps(f)) is f
    assert copy.deepcopy(f) is f and copy.copy(f) is f


def test_hash_is_structural_not_by_id() -> None:
    # The same formula built in a fresh interpreter with the same hash seed hashes equal.
    code = "from ltlsynth.ltl.formula import *;print(hash(G(Implies(Ap('a'), F(Ap('b'))))))"
    env = {"PYTHONHASHSEED": "7"}
    outs = {
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
        ).stdout
        for _ in range(2)
    }
    assert len(outs) == 1


def test_type_errors() -> None:
    with pytest.raises(TypeError):
        Not("a")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        U(a, 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        Ap("")


def test_views() -> None:
    f = U(a, And(b, X(a)))
    assert f.aps() == {"a", "b"}
    assert f.size() == 6
    assert f.depth() == 3
    subs = list(f.subformulas())
    assert subs[-1] is f and len(subs) == len(set(subs))
    assert subs.index(a) < subs.index(X(a))
