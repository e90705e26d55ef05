"""Figure 2 and its tables from the runs that scripts/figure2.sh wrote.

Usage: python scripts/figure2_report.py RUNS_DIR OUT_DIR

RUNS_DIR holds normalised/ (the +experiment=figure2 preset), fixed/ (the paper's
fixed step over a wider lr grid) and multirun_check/ (part of the preset's grid
as one job per run). Protocol, as in the paper (D.1): for every (env, p) the lr
with the highest final-window return is selected; the "best" p of an env is the
p whose selected lr gives the highest final-window return. Figure 2 plots, per
env, p = 2 against p = 3, 4, 5 and the best p, each at its selected lr, mean
+- standard error over seeds. Writes into OUT_DIR: figure2.png,
figure2_fixed_step.png, best_lr_per_p_{normalised,fixed}.{md,tex,csv},
best_p.{md,tex,csv}, curves.csv (the plotted curves), multirun_check.md and
README.md (provenance and the answers, generated).
"""

import argparse
import os
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd

from vrmpo import report
from vrmpo.results import cpu_name, read_runs, write_csv

FINAL = 0.1  # final window: the last 10% of iterations
SHOWN = (2.0, 3.0, 4.0, 5.0)


def selected(runs: pd.DataFrame):
    """(summary, best lr per (env, p), best p per env) of one variant."""
    table = report.per_env(runs, lambda g: report.summary(g, "return_mean", FINAL))
    per_p = report.best(table, over="lr").sort_values(["env", "p"]).reset_index(drop=True)
    # On a tie (MountainCar: every p scores -200) the best p is 2, so a tie never reads as "p != 2".
    ranked = per_p.assign(not_two=~np.isclose(per_p.p, 2.0)).sort_values(["final_mean", "not_two"],
                                                                          ascending=[False, True])
    top = ranked.drop_duplicates("env").drop(columns="not_two").sort_values("env").reset_index(drop=True)
    return table, per_p, top


def figure(runs, per_p, top, path, title):
    keep = per_p[per_p.p.round(3).isin(SHOWN) | per_p.set_index(["env", "p"]).index.isin(
        top.set_index(["env", "p"]).index)]
    chosen = runs.merge(keep[["env", "p", "lr"]], on=["env", "p", "lr"])
    curve = report.per_env(chosen, lambda g: report.curves(g, "return_mean"))
    best_p = dict(zip(top.env, top.p))
    labels = [f"{p:g}" + (" (best)" if np.isclose(p, best_p[e]) else "") + f", lr={lr:g}"
              for e, p, lr in zip(curve.env, curve.p, curve.lr)]
    report.plot_curves(curve.assign(p=labels), path, panel="env", hue=["p"], ylabel=f"mean return ({title})")
    return curve


def answer(per_p: pd.DataFrame, top: pd.DataFrame) -> pd.DataFrame:
    """Per env: the best p against p = 2, and whether they differ by more than 2 combined SE."""
    rows = []
    for env, t in top.set_index("env").iterrows():
        two = per_p[(per_p.env == env) & np.isclose(per_p.p, 2.0)].iloc[0]
        gap = t.final_mean - two.final_mean
        se = float(np.hypot(t.final_se, two.final_se))
        rows.append({"env": env, "best_p": t.p, "best_lr": t.lr, "best_final": t.final_mean,
                     "best_se": t.final_se, "p2_lr": two.lr, "p2_final": two.final_mean, "p2_se": two.final_se,
                     "best_p_is_not_2": bool(gap > 0), "gap_over_2se": bool(gap > 2 * se)})
    return pd.DataFrame(rows)


def multirun_check(runs_dir: Path, preset: pd.DataFrame) -> str:
    single = read_runs(runs_dir / "multirun_check")
    key = ["env", "p", "lr", "seed", "iteration"]
    grid = preset.merge(single[key], on=key).sort_values(key).reset_index(drop=True)
    single = single.sort_values(key).reset_index(drop=True)
    same = [c for c in single.columns if c in grid.columns]
    equal = (grid[same] == single[same]) | (grid[same].isna() & single[same].isna())
    diff = np.max(np.abs(grid.return_mean.to_numpy() - single.return_mean.to_numpy()))
    return (f"{len(single)} rows of {single.groupby(['p', 'seed']).ngroups} one-job-per-run runs "
            f"(cartpole, lr 0.04, p in {{1.5, 3}}, seeds 0-1) against the same rows of the vmapped preset: "
            f"{int(equal.all(axis=1).sum())} of {len(single)} rows identical in every column; "
            f"largest |return_mean| difference {diff:g}.\n")


def main(runs_dir, out_dir):
    runs_dir, out = Path(runs_dir), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    norm_runs = read_runs(runs_dir / "normalised")
    fixed_runs = read_runs(runs_dir / "fixed")
    _, norm_p, norm_top = selected(norm_runs)
    fixed_table, fixed_p, fixed_top = selected(fixed_runs)
    curve = figure(norm_runs, norm_p, norm_top, out / "figure2.png", "normalised step")
    figure(fixed_runs, fixed_p, fixed_top, out / "figure2_fixed_step.png", "fixed step")
    write_csv(curve, out / "curves.csv")
    cols = ["env", "p", "lr", "seeds", "diverged", "final_mean", "final_se", "max_average", "max_average_se"]
    report.write_tables(norm_p[cols], out / "best_lr_per_p_normalised")
    report.write_tables(fixed_p[cols], out / "best_lr_per_p_fixed")
    answers = pd.concat([answer(norm_p, norm_top).assign(step_size="normalised"),
                         answer(fixed_p, fixed_top).assign(step_size="fixed")], ignore_index=True)
    report.write_tables(answers, out / "best_p")
    check = multirun_check(runs_dir, norm_runs)
    (out / "multirun_check.md").write_text(check)
    wall = int((runs_dir / "normalised" / "wall_seconds.txt").read_text())
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            check=False).stdout.strip()
    cpu = cpu_name()
    in_range = fixed_table[fixed_table.lr >= 0.0099].groupby("env").final_mean.max()
    paper_range = ", ".join(f"{env} {value:.1f}" for env, value in in_range.items())
    edges = []
    for name, runs, per_p in (("normalised", norm_runs, norm_p), ("fixed", fixed_runs, fixed_p)):
        low, high = runs.lr.min(), runs.lr.max()
        at_edge = per_p[np.isclose(per_p.lr, low) | np.isclose(per_p.lr, high)]
        at_edge = at_edge[at_edge.env != "mountain_car"]  # every lr ties there at -200
        edges.append(f"{name}: " + (", ".join(f"{e} p={p:g} (lr {lr:g})" for e, p, lr in
                                             zip(at_edge.env, at_edge.p, at_edge.lr)) or "none"))
    budget = int(norm_runs.trajectories.max())
    seeds = sorted(norm_runs.seed.unique())
    lines = [
        "# Figure 2: MPO with l_p mirror maps (generated by scripts/figure2_report.py)\n",
        (f"- Command: `scripts/figure2.sh` at commit {commit}; machine: {cpu}, {len(os.sched_getaffinity(0))} "
        f"cores, CPU only."),
        (f"- Budget: {budget} trajectories per run (one per MPO iteration), seeds {seeds[0]}-{seeds[-1]}, "
        f"gamma 0.99, the 200-100 ReLU MLP, reward-to-go gradients."),
        (f"- `vrmpo-train +experiment=figure2` (normalised step, lr in {{0.01, 0.02, 0.04, 0.08, 0.1}}, 13 p x "
        f"5 seeds per compiled job, 15 jobs): {wall} s wall clock ({wall / 60:.1f} min)."),
        ("- The normalised step (every step has Euclidean length lr) is NOT in the paper; the fixed-step runs "
        "use the paper's update with lr in {1e-7, ..., 1e-1}, tuned per p. With the fixed step and the "
        f"paper's lr range (0.01 and 0.1), the best final-window return over all p is: {paper_range}."),
        (f"- Selection: per (env, p) the lr with the highest mean return over the last {FINAL:.0%} of "
        "iterations; best p = the p with the highest such value. Error bars and +- are standard errors over seeds."),
        "",
        "## Is the best p different from 2?\n",
        answers.to_markdown(index=False, floatfmt=".4g"),
        "",
        "`gap_over_2se`: the best p beats p = 2 by more than two combined standard errors.",
        "",
        "Selected lr at an end of its grid (a wider grid might do better there): " + "; ".join(edges) + ".",
        "",
        "## Same rows from an ordinary multirun\n",
        check,
        "## Files\n",
        ("figure2.png (normalised step), figure2_fixed_step.png (paper's fixed step), "
        "best_lr_per_p_{normalised,fixed}.{md,tex,csv}, best_p.{md,tex,csv}, curves.csv (the plotted "
        "curves), multirun_check.md. The raw runs (runs/) are not committed; the script regenerates them."),
    ]
    (out / "README.md").write_text("\n".join(lines) + "\n")
    print(answers.to_string(index=False))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs_dir", metavar="RUNS_DIR", help="figure2.sh's normalised/, fixed/, multirun_check/")
    ap.add_argument("out_dir", metavar="OUT_DIR", help="where the figure and tables go")
    args = ap.parse_args()
    main(args.runs_dir, args.out_dir)
