"""What a new user tripped on (issue 24, items 2 and 4-10), each checked where it broke.

Item 1 (a bundled spec name for ``sweep``) is in ``tests/test_cli_sweep.py``, item 3's
progress bars in ``tests/test_progress.py``, item 8's named ``--classify`` columns in
``tests/test_cli_ltl.py``.
"""

from __future__ import annotations

import html
import json
import re
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from ltlsynth.check.run import check_policy, portable_path
from ltlsynth.cli import main
from ltlsynth.data import bundled_spec
from ltlsynth.policyfile import load_policy, save_policy
from ltlsynth.report.render import render_html, render_markdown
from tests.test_check_value import fixed_policy

ROOT = Path(__file__).resolve().parents[1]


def test_cvxpy_is_a_main_dependency():
    """Item 2: ``check --abstraction`` after the README's main install must find cvxpy (it
    was an extra, so the LP failed after the Monte Carlo runs)."""
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(re.match(r"cvxpy\b", d) for d in deps)


def test_the_value_calibration_shows_one_interval_and_its_sentence_names_it():
    """Item 4: the report showed a Student-t interval that excluded the prediction beside a
    sentence saying it lay inside "the interval"."""
    cert = check_policy(fixed_policy(), runs=200)
    v = cert.value
    assert v is not None
    # a prediction inside the empirical-Bernstein interval but outside the t interval
    mid = (v["lower"] + v["t_lower"]) / 2 if v["lower"] < v["t_lower"] else v["lower"]
    cert = replace(cert, value={**v, "predicted_mean": mid})
    for text, method in ((render_markdown(cert), v["method"]), (render_html(cert), None)):
        assert "Student t" not in text
        assert f"inside the {method or html.escape(v['method'])} interval" in text


def test_the_cs_row_is_the_headlines_interval_with_epsilon():
    """Item 5: with ``--epsilon --method cs`` the headline and the table's cs row were two
    different confidence sequences (ε-tuned and plug-in) under one name."""
    cert = check_policy(fixed_policy(), epsilon=0.1, method="cs")
    (row,) = [r for r in cert.bounds if r.method == "cs"]
    assert (row.lower, row.upper) == (cert.lower, cert.upper)
    assert "stopped on" in row.note
    other = check_policy(fixed_policy(), runs=200, method="cp")
    (row,) = [r for r in other.bounds if r.method == "cs"]
    assert "plug-in" in row.note


def test_synth_json_counts_the_kept_cycle_as_the_text_does(tmp_path: Path):
    """Item 6: ``synth --json``'s ``best_cycle`` was one less than the text's iteration."""
    spec = str(bundled_spec("corridor_avoid_until"))
    args = ["synth", spec, "--cycles", "2", "--episodes", "1", "--hidden", "8", "--epochs", "1"]
    runner = CliRunner()
    j = runner.invoke(main, [*args, "--allow-fail", "-q", "--json", "-o", str(tmp_path / "a.pt")])
    t = runner.invoke(main, [*args, "--allow-fail", "-q", "-o", str(tmp_path / "b.pt")])
    best = json.loads(j.stdout.strip().splitlines()[-1])["best_cycle"]
    m = re.search(r"best policy \(iteration (\d+)", t.stdout)
    assert m is not None and int(m.group(1)) == best >= 1


def test_runs_are_drawn_in_the_mission_area_view_too():
    """Item 7: ``plot --trajectories`` drew the runs only on the whole map, a few pixels on a
    large one; the zoomed mission-area view had none."""
    from ltlsynth.envs.registry import load_env
    from ltlsynth.plotting import Run, trajectories_figure

    env = load_env("mars-melas")
    s0 = np.asarray(env.reset_batch(1, np.random.default_rng(0)))[0]
    states = np.vstack([s0, s0 + 0.5, s0 + 1.0])
    fig = trajectories_figure(env, [Run(states=states, outcome="success")])
    ax = fig.axes[0]
    insets = [a for a in ax.child_axes if a.get_label() == "mission-area"]
    if not insets:
        pytest.skip("this map's picture has no mission-area view")
    assert any(line.get_gid() == "run-success" for line in insets[0].get_lines())


def test_the_automaton_caption_names_only_what_is_drawn():
    """Item 7: the caption described jumps and an initial part the automaton lacked."""
    from ltlsynth.automata.plain import automaton_to_plain
    from ltlsynth.automata.translate import translate
    from ltlsynth.report.plots import automaton_caption

    safety = automaton_to_plain(translate("G a", kind="ldba"))
    assert "jump" not in automaton_caption(safety)
    recurrence = automaton_to_plain(translate("F G a", kind="ldba"))
    assert recurrence["jumps"] and "ε-jumps dashed" in automaton_caption(recurrence)


def test_a_certificate_names_no_folder_of_this_machine(tmp_path: Path, monkeypatch):
    """Item 8: the committed certificate carried a machine path (``policy_path``)."""
    path = tmp_path / "deep" / "p.pt"
    path.parent.mkdir()
    save_policy(fixed_policy(), path)
    monkeypatch.chdir(tmp_path)
    assert check_policy(path.resolve(), runs=50).policy_path == "deep/p.pt"
    monkeypatch.chdir(ROOT)
    assert portable_path(path.resolve()) == "p.pt"
    assert portable_path("rel/x.pt") == "rel/x.pt"


def test_checking_docs_list_every_check_option():
    """Item 8: docs/checking.md's option table lacked -q, --workers, --ray, --ray-address,
    and said training takes about 15 s."""
    text = (ROOT / "docs" / "checking.md").read_text()
    for opt in ("`-q`", "`--workers K`", "`--ray`", "`--ray-address ADDR`"):
        assert opt in text, opt
    assert "about 15 s" not in text


def test_a_run_in_a_checkout_leaves_no_untracked_report():
    """Item 8: ``ltlsynth run`` in a checkout left ``*.report/`` untracked."""
    lines = (ROOT / ".gitignore").read_text().splitlines()
    assert "*.report/" in lines


def test_a_formula_that_simplifies_an_ap_away_gives_a_policy_check_accepts(tmp_path: Path):
    """Item 9: ``F t & (u | !u)`` synthesised, then check refused the policy file ("the
    binding does not bind the APs of the spec's formula")."""
    text = (
        "env corridor\noption horizon = 20\noption runs = 50\n"
        "ap t = goal\nap u = hole\nformula\n  F t & (u | !u)\n"
    )
    spec = tmp_path / "s.ltl"
    spec.write_text(text)
    out = tmp_path / "s.pt"
    r = CliRunner().invoke(
        main,
        ["synth", str(spec), "--cycles", "1", "--episodes", "1", "--hidden", "4", "--epochs", "1",
         "--allow-fail", "-q", "-o", str(out)],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    pol = load_policy(out)
    assert set(pol.binding) == {"t"}
    r = CliRunner().invoke(main, ["check", str(out), "--runs", "20", "-q"])
    assert r.exit_code in (0, 3, 4), r.output


def test_the_sprt_sentence_states_its_decision_and_indifference_region():
    """Item 10: the SPRT's sentence stated a bound ("≤ 0.4410") that did not exclude θ
    beside a FAIL, and the rule never named the indifference region θ ± δ."""
    pol = fixed_policy()
    for theta in (0.2, 0.999):
        cert = check_policy(pol, runs=2000, method="sprt", threshold=theta, indifference=0.01)
        (row,) = [r for r in cert.bounds if r.method == "sprt"]
        assert (row.lower, row.upper) == pytest.approx((theta - 0.01, min(theta + 0.01, 1.0)))
        assert "indifference region" in cert.sentence and "indifference region" in cert.rule
        if cert.judgement == "FAIL":
            assert f"< {theta:g}" in cert.sentence
        elif cert.judgement == "PASS":
            assert f"≥ {theta:g}" in cert.sentence
    plain = check_policy(pol, runs=100)
    assert not [r for r in plain.bounds if r.method == "sprt"]  # no θ: no SPRT row


def test_report_md_has_the_value_rows_of_the_html():
    """Item 8: report.md lacked rows the HTML report has (the learner's U(s0))."""
    cert = check_policy(fixed_policy(), runs=100)
    cert = replace(cert, value={**cert.value, "trained_value": 0.5})
    assert "learner's U(s0) at the kept cycle" in render_html(cert)
    assert "| learner's U(s0) at the kept cycle | 0.5000 |" in render_markdown(cert)
