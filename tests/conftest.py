"""Shared pytest configuration: hypothesis profiles.

``HYPOTHESIS_PROFILE=ci`` (the default) keeps the default run short; ``thorough`` is for the
slow runs.
"""

import os

from hypothesis import HealthCheck, settings

import ltlsynth  # noqa: F401  (pins the float kernels before any test computes)

settings.register_profile(
    "ci",
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
settings.register_profile("thorough", max_examples=2000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _short_sound_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """Bound the sound abstraction that every check computes by default to a few seconds and
    cells inside tests (the tests of the sound figures pass their own budgets), so that a
    test of something else never spends the product's one-minute default on it."""
    from ltlsynth.check.sound import certify

    monkeypatch.setattr(certify, "DEFAULT_SECONDS", 5.0)
    monkeypatch.setattr(certify, "DEFAULT_CELLS", 4000)
