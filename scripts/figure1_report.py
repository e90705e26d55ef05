"""Figure 1 and its table from the metrics.csv files that scripts/figure1.sh wrote.

Usage: python scripts/figure1_report.py RUNS_DIR OUT_DIR
RUNS_DIR holds <start>/<algo>/metrics.csv. Writes into OUT_DIR: figure1.png,
table.md, lr_selection.csv and curves.csv (per seed, the selected lr only).

Protocol: for each (start, algo) the lr with the highest mean of value_exact
over seeds and over a common grid of trajectory counts (the area under the
mean curve) is selected. The value at x trajectories is that of the latest
policy that had sampled at most x trajectories, so a method with big batches
is never credited early.
"""

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from vrmpo.envs.short_corridor import OPTIMAL_VALUE
from vrmpo.results import read_runs

ALGOS = ["vpg", "reinforce", "mpo", "vrmpo"]
STARTS = {"paper": "paper start, theta_0 ~ U[-0.5, 0.5]^2", "hard": "hard start, p_right = 0.05"}
TOL = 0.1
STEP = 16  # common x grid, in trajectories


def on_grid(runs: pd.DataFrame, xs: np.ndarray) -> pd.DataFrame:
    """value_exact of each (start, algo, lr, seed) at the trajectory counts ``xs`` (step function)."""
    out = []
    for key, g in runs.groupby(["start", "algo", "lr", "seed"]):
        g = g.sort_values("trajectories")
        idx = np.searchsorted(g.trajectories.to_numpy(), xs, side="right") - 1
        keep = idx >= 0
        out.append(pd.DataFrame(dict(zip(["start", "algo", "lr", "seed"], key)) | {
            "trajectories": xs[keep], "value_exact": g.value_exact.to_numpy()[idx[keep]]}))
    return pd.concat(out, ignore_index=True)


def first_within(xs: np.ndarray, values: np.ndarray) -> float:
    hit = np.nonzero(values >= OPTIMAL_VALUE - TOL)[0]
    return float(xs[hit[0]]) if len(hit) else np.nan


def count(x: float) -> str:
    return "never" if np.isnan(x) else f"{x:.0f}"


def main(runs_dir: str, out_dir: str) -> None:
    plt.switch_backend("Agg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = []
    for start in STARTS:
        frame = read_runs(Path(runs_dir) / start)
        frames.append(frame.assign(start=start))
    runs = pd.concat(frames, ignore_index=True)
    budget = int(runs.trajectories.max())
    xs = np.arange(STEP, budget + 1, STEP)
    grid = on_grid(runs, xs)

    auc = (grid.replace(-np.inf, np.nan).groupby(["start", "algo", "lr"]).value_exact
           .agg(lambda v: v.mean() if v.notna().all() else -np.inf).rename("auc").reset_index())
    auc["selected"] = auc.auc == auc.groupby(["start", "algo"]).auc.transform("max")
    auc.to_csv(out / "lr_selection.csv", index=False, float_format="%.5g")
    chosen = auc[auc.selected][["start", "algo", "lr"]]
    curves = grid.merge(chosen, on=["start", "algo", "lr"])
    curves.to_csv(out / "curves.csv", index=False, float_format="%.6g")

    rows = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (start, title) in zip(axes, STARTS.items()):
        for algo in ALGOS:
            c = curves[(curves.start == start) & (curves.algo == algo)]
            piv = c.pivot(index="trajectories", columns="seed", values="value_exact")
            mean, std = piv.mean(axis=1), piv.std(axis=1, ddof=0)
            lr = c.lr.iloc[0]
            ax.plot(piv.index, mean, label=f"{algo} (lr {lr:g})")
            ax.fill_between(piv.index, mean - std, mean + std, alpha=0.2)
            per_seed = [first_within(piv.index.to_numpy(), piv[s].to_numpy()) for s in piv.columns]
            rows.append({"start": start, "algo": algo, "lr": f"{lr:g}", "seeds": piv.shape[1],
                         "v at 0": f"{runs[(runs.start == start) & (runs.algo == algo) & (runs.iteration == 1)].value_exact.mean():.2f}",
                         f"mean curve within {TOL} (trajectories)": count(
                             first_within(piv.index.to_numpy(), mean.to_numpy())),
                         "median seed first within (trajectories)": count(
                             np.nanmedian(per_seed) if np.isfinite(per_seed).any() else np.nan),
                         "seeds ever within": f"{int(np.isfinite(per_seed).sum())}/{len(per_seed)}",
                         "final v (mean +- std)": f"{mean.iloc[-1]:.3f} +- {std.iloc[-1]:.3f}"})
        ax.axhline(OPTIMAL_VALUE, ls="--", color="k", lw=1, label=f"v* = {OPTIMAL_VALUE:.3f}")
        ax.set_title(f"Short Corridor, {title}")
        ax.set_xlabel("trajectories")
        ax.set_ylabel("start-state value J(theta)")
        ax.set_ylim(-30 if start == "hard" else -14, -11)
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "figure1.png", dpi=130)
    table = pd.DataFrame(rows)
    (out / "table.md").write_text(
        f"Short Corridor, {int(runs.seed.nunique())} seeds, budget {budget} trajectories per run. "
        f"v* = {OPTIMAL_VALUE:.3f}; 'within' means J(theta) >= v* - {TOL}.\n\n"
        + table.to_markdown(index=False, disable_numparse=True) + "\n")
    print(table.to_string(index=False))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs_dir", metavar="RUNS_DIR", help="figure1.sh's <start>/<algo>/metrics.csv")
    ap.add_argument("out_dir", metavar="OUT_DIR", help="where the figure and tables go")
    args = ap.parse_args()
    main(args.runs_dir, args.out_dir)
