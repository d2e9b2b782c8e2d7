"""The sound bound on P(φ) for trained policies on the bundled specs, against Monte Carlo.

For each spec (default: both Mars tasks, the patrol specs, the room and the corridor) the
script trains a policy (``ltlsynth synth SPEC --seed S``; about 10 s of CPU for a Mars task)
or reads one given with ``--policy SPEC=PATH``, then prints one row per (spec, refinement):

    spec | refine | L | U | MC estimate (H-bounded) | MC P(φ) ≤ (bad prefixes) | MC − L | cells | s

``MC estimate`` is the H-bounded figure of ``ltlsynth check`` on the spec's horizon (the
Monte Carlo estimate the sound bound is compared with), ``MC − L`` the gap between it and
the sound lower bound; ``s`` the seconds of the sound computation alone, whose ratio to the
Monte Carlo check's seconds (measured in the same run) is printed beside it.  With
``--pictures DIR`` it writes, per spec, an SVG of the map with the explored cells whose
bounds differ most (the loose cells) drawn over it.

    python benchmarks/sound.py                        # everything, trained here
    python benchmarks/sound.py --specs mars_exp1 mars_exp2 --seconds 120
    python benchmarks/sound.py --policy mars_exp1=melas.pt --pictures /tmp/sound
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPECS = [
    "mars_exp1",
    "mars_exp2",
    "patrol_surveillance",
    "patrol_ordered",
    "room_reach_avoid",
    "corridor_avoid_until",
]


def train(spec: str, seed: int, out: Path) -> Path:
    path = out / f"{spec}-{seed}.pt"
    if not path.exists():
        subprocess.run(
            [
                sys.executable,
                "-m",
                "ltlsynth",
                "synth",
                str(ROOT / "specs" / f"{spec}.ltl"),
                "--seed",
                str(seed),
                "-o",
                str(path),
                "-q",
                "--allow-fail",
            ],
            check=False,
            stdout=subprocess.DEVNULL,
        )
    return path


def picture(setup, res, path: Path) -> None:  # type: ignore[no-untyped-def]
    """The map with the loose cells (shade: U - L of the cell's product states)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    env = setup.product.env
    if env.state_dim != 2 or not res.gap_cells:
        return
    try:
        from ltlsynth.envs.plot import env_figure

        fig = env_figure(env, title=f"loose cells: {len(res.gap_cells)} widest of the abstraction")
        ax = fig.axes[0]
    except Exception:
        fig, ax = plt.subplots(figsize=(7, 5))
    for x0, y0, x1, y1, g in res.gap_cells:
        ax.add_patch(
            Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                facecolor=(0.85, 0.1, 0.1, 0.25 + 0.7 * g),
                edgecolor="none",
                zorder=5,
            )
        )
    fig.savefig(path, format="svg", bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--specs", nargs="*", default=SPECS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", action="append", default=[], help="SPEC=PATH (skip training)")
    ap.add_argument("--seconds", type=float, default=110.0, help="time budget of the refinement")
    ap.add_argument("--cells", type=int, default=20_000, help="cell budget of the refinement")
    ap.add_argument("--gap", type=float, default=0.01)
    ap.add_argument("--runs", type=int, default=1000, help="Monte Carlo runs")
    ap.add_argument("--pictures", type=Path, default=None)
    args = ap.parse_args()

    from ltlsynth.check.run import check_policy, policy_setup
    from ltlsynth.check.sound.certify import policy_possible, sound_bounds
    from ltlsynth.policyfile.files import load_policy

    given = dict(p.split("=", 1) for p in args.policy)
    tmp = Path(tempfile.mkdtemp(prefix="ltlsynth-sound-bench-"))
    if args.pictures:
        args.pictures.mkdir(parents=True, exist_ok=True)
    head = (
        f"{'spec':22} {'refine':>6} {'L':>7} {'U':>7} {'MC est':>7} {'MC ≤':>7} "
        f"{'MC−L':>7} {'cells':>6} {'s':>6} {'s/MC':>6}  note"
    )
    print(head)
    print("-" * len(head))
    for spec in args.specs:
        t = time.perf_counter()
        path = Path(given[spec]) if spec in given else train(spec, args.seed, tmp)
        t_train = time.perf_counter() - t
        t = time.perf_counter()
        cert = check_policy(path, runs=args.runs, sound=False)
        t_mc = time.perf_counter() - t
        setup = policy_setup(load_policy(path))
        for refine in (False, True):
            possible, notes = policy_possible(setup.policy, setup.product)
            t = time.perf_counter()
            res = sound_bounds(
                setup.product,
                possible,
                max_cells=args.cells,
                seconds=args.seconds,
                gap=args.gap,
                refine=refine,
                notes=notes,
                act=setup.policy.act,
            )
            secs = time.perf_counter() - t
            if res.lower is None:
                print(
                    f"{spec:22} {'yes' if refine else 'no':>6} {'—':>7} {'—':>7} "
                    f"{cert.estimate:7.4f} {cert.infinite_upper:7.4f} {'—':>7} {'—':>6} "
                    f"{secs:6.1f} {'':>6}  no sound figure: {res.reason}"
                )
                break
            note = "; ".join(res.notes)[:80]
            print(
                f"{spec:22} {'yes' if refine else 'no':>6} {res.lower:7.4f} {res.upper:7.4f} "
                f"{cert.estimate:7.4f} {cert.infinite_upper:7.4f} {cert.estimate - res.lower:7.4f} "
                f"{res.cells:6d} {secs:6.1f} {secs / max(t_mc, 1e-9):6.1f}  {note}"
            )
            if refine and args.pictures:
                picture(setup, res, args.pictures / f"{spec}-loose-cells.svg")
        sys.stdout.flush()
        del t_train


if __name__ == "__main__":
    main()
