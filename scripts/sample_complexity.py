"""Table 1 of the paper made empirical: trajectories until ||grad J(theta_t)|| <= eps, per estimator.

    python scripts/sample_complexity.py --env short_corridor --out results/sample_complexity/short_corridor
    python scripts/sample_complexity.py --env random_mdp --out results/sample_complexity/random_mdp

The protocol (every number below is a flag; the defaults per env are in ``ENV_DEFAULTS``):

- Env: ``short_corridor`` from theta = 0 (p_right = 0.5, v = -12, ||grad J|| = 2.83; episodes cut at
  200 steps, which from there only a diverged run reaches, so those cost 5x less than at 1000), or
  ``random_mdp`` from theta = 0 (||grad J|| = 0.62). Linear softmax policy, the exact diagnostics on
  (``diagnostics=true``), and the Euclidean mirror map for every estimator: Table 1 measures ||grad J||
  (its caption: with psi = 1/2 ||.||_2^2 the Bregman gradient mapping is the gradient).
- Batches follow each estimator's theory as eps shrinks, with r = eps_0 / eps (eps_0: the largest eps):
  vpg, reinforce: ``big_batch`` = N r^2 per iteration (Ghadimi-Lan's O(eps^-4) needs sigma^2 / N <= eps^2);
  mpo: one trajectory per iteration, whatever eps (Algorithm 1; Theorem 2 claims E||G||^2 = O(ln N / N));
  vrmpo, srvr_pg, hapg, storm_pg, page_pg: N1 = N1_0 r^2, N2 = m - 1 = N2_0 r (Theorem 3, and the
  SARAH/SPIDER schedule of their papers), PAGE-PG with refresh_prob = N2 / (N1 + N2) (its paper's
  p = b / (B + b), so a step costs O(N2) trajectories on average; 0.2, the preset, at eps_0); svrpg:
  N1 = N1_0 r^2, N2 = N2_0 r^(4/3), m - 1 = N2_0 r^(2/3) (Xu, Gao and Gu 2020's improved analysis).
  STORM-PG's beta stays at its preset 0.2. The step size is constant in eps, as in the theorems.
- Step size: per estimator, tuned once at eps_ref (the middle of the grid) over ``--lrs`` on
  ``--tune-seeds`` seeds that the evaluation does not use (1000, 1001, ...), all lrs in one vmapped run
  (``sweep.lr``): among the lrs whose tuning runs all stay stable (``stays_stable``: ||grad J(theta_t)||
  finite and at most 10 ||grad J(theta_0)||; a softmax policy run off to p = 0 or 1 fails it), the one
  with the smallest median N(eps_ref), a run that never reaches eps_ref counting as its cap; ties go
  to the smaller lr.
- Evaluation: ``--seeds`` seeds (0, 1, ...) per (estimator, eps), each run capped at
  cap(eps) = ``--cap0`` r^3 trajectories (the same cap for every estimator, hence equal budgets).
- N(eps) of a run: the trajectories it consumed before the first iterate with ||grad J(theta_t)|| <= eps
  (the CSV's ``trajectories`` up to the row before it). A run that never gets there is censored.
- Fit: least squares of log median N(eps) on log(1/eps), over the eps at which more than half the seeds
  reached eps; 95% CI from 2000 bootstrap resamples of the seeds.

Outputs in OUT: ``runs/<estimator>_<k>/metrics.csv`` (k: eps index, or ``tune``, or ``all`` where the
schedule does not depend on eps) with ``overrides.txt``; ``hits.csv`` (estimator, eps, seed, N or NaN);
``table1.md`` / ``.tex`` / ``.csv``; ``sample_complexity.png`` (log-log); ``variance.png`` and
``variance.csv`` (||G_t - grad J(theta_t)||^2, median and mean over seeds, against iteration and against
trajectories, in the eps_ref runs: equal budgets); ``README.md`` (command, machine, budgets, seeds, lrs).
Runs already in OUT with the same overrides are kept, so a killed call resumes.
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import time
from pathlib import Path

import bench_ppo_peer  # scripts/: cpu_name
import jax
import matplotlib
import numpy as np
import pandas as pd
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException

from vrmpo import train
from vrmpo.cli import _conf_dir, one_line
from vrmpo.config import ConfigError, from_hydra
from vrmpo.results import METRICS_FILE, write_csv, write_text

matplotlib.use("Agg")
import matplotlib.pyplot as plt

# estimator preset -> (theoretical exponent of 1/eps, its source, batch schedule)
THEORY = {
    "vpg": (4.0, "O(eps^-4), Table 1", "mc"),
    "reinforce": (4.0, "O(eps^-4), Table 1", "mc"),
    "mpo": (2.0, "O~(eps^-2), Theorem 2 (ln N / N)", "one"),
    "svrpg": (10 / 3, "O(eps^-10/3), Table 1 (Xu et al.)", "svrpg"),
    "srvr_pg": (3.0, "O(eps^-3), Xu et al. 2020", "recursive"),
    "hapg": (3.0, "O(eps^-3), Table 1", "recursive"),
    "vrmpo": (3.0, "O(eps^-3), Table 1 / Theorem 3", "recursive"),
    "storm_pg": (3.0, "O(eps^-3), Yuan et al. 2020", "recursive"),
    "page_pg": (3.0, "O(eps^-3), Gargiani et al. 2022", "page"),
}
SMOOTH = 25  # iterations in the variance figure's rolling median
ENV_DEFAULTS = {
    "short_corridor": {"eps": [1.0, 0.7071, 0.5, 0.3536, 0.25, 0.1768], "cap0": 500, "lrs": [3e-4, 1e-3, 3e-3, 1e-2, 3e-2],
                       "extra": ["env.policy.init_theta=[0,0]", "env.horizon=200"]},
    # 4 eps, not 6: its rollouts cost several times the corridor's on the CPU
    "random_mdp": {"eps": [0.2, 0.1414, 0.1, 0.0707], "cap0": 500, "lrs": [0.01, 0.03, 0.1, 0.3, 1.0],
                   "extra": ["env.policy.init_theta=[" + ",".join(["0"] * 15) + "]"]},
}


def _up(x: float) -> int:
    """ceil, forgiving the last digits of an eps given to 4 places (1 / 0.7071 ** 2 = 2.00003)."""
    return math.ceil(x * (1 - 1e-4))


def schedule(kind: str, r: float, n: int, n1: int, n2: int) -> list[str]:
    """Batch overrides at r = eps_0 / eps (module docstring)."""
    up = _up
    if kind == "mc":
        return [f"algo.big_batch={up(n * r ** 2)}"]
    if kind == "one":
        return []
    if kind == "svrpg":
        return [f"algo.big_batch={up(n1 * r ** 2)}", f"algo.batch={up(n2 * r ** (4 / 3))}",
                f"algo.inner_steps={up(n2 * r ** (2 / 3))}"]
    big, small = up(n1 * r ** 2), up(n2 * r)
    coin = [f"algo.estimator.refresh_prob={small / (big + small):.6g}"] if kind == "page" else []
    return [f"algo.big_batch={big}", f"algo.batch={small}", f"algo.inner_steps={small}", *coin]


def first_hits(frame: pd.DataFrame, eps: float, column: str | None = None) -> pd.Series:
    """Per (seed, lr): the trajectories consumed before the first row with grad_norm_exact <= eps (NaN: never),
    or that row's ``column``."""
    out = {}
    for key, run in frame.sort_values("iteration").groupby(["lr", "seed"]):
        before = np.concatenate([[0], run.trajectories.to_numpy()[:-1]])
        values = before if column is None else run[column].to_numpy()
        hit = np.flatnonzero(run.grad_norm_exact.to_numpy() <= eps)
        out[key] = float(values[hit[0]]) if hit.size else np.nan
    return pd.Series(out, name="n").rename_axis(["lr", "seed"])


def stays_stable(runs: pd.DataFrame) -> bool:
    """Whether every run keeps ||grad J(theta_t)|| finite and within 10x its start (no divergence)."""
    runs = runs.sort_values(["seed", "iteration"])
    norm = runs.grad_norm_exact
    return bool((np.isfinite(norm) & (norm <= 10 * runs.groupby("seed").grad_norm_exact.transform("first"))).all())


def run_one(out: Path, overrides: list[str]) -> pd.DataFrame:
    """One vrmpo-train run into ``out`` (kept when ``out`` holds it with the same overrides)."""
    made = out / "overrides.txt"
    if (out / METRICS_FILE).is_file() and made.is_file():
        if made.read_text().strip() != shlex.join(overrides):
            sys.exit(f"sample_complexity.py: error: {out} was made with `{made.read_text().strip()}`, not "
                     f"`{shlex.join(overrides)}`; use another --out")
        print(f"{out.name}: kept", flush=True)
        return pd.read_csv(out / METRICS_FILE)
    start = time.perf_counter()
    try:
        with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
            run = from_hydra(compose("config", overrides=overrides))
    except (ConfigError, HydraException) as error:
        sys.exit(f"sample_complexity.py: error: {out.name}: {one_line(error)}")
    frame = train.run(run, out, echo=lambda line: print(f"{out.name}: {line}", flush=True)
                      if not line.startswith("  ") else None)
    write_text(out / "seconds.txt", f"{time.perf_counter() - start:.1f}\n")  # compile and run
    write_text(made, shlex.join(overrides) + "\n")
    return frame


def fit(hits: pd.DataFrame, boot: int, rng: np.random.Generator) -> dict:
    """Slope of log median N on log(1/eps) over the eps that most seeds reached, with a seed-bootstrap CI."""
    table = hits.pivot(index="seed", columns="eps", values="n")  # seeds x eps
    reached = table.notna().mean() > 0.5
    cols = [e for e in table.columns if reached[e] and (table[e] > 0).any()]
    if len(cols) < 2:
        return {"slope": np.nan, "lo": np.nan, "hi": np.nan, "eps_fitted": len(cols)}
    x = np.log(1 / np.asarray(cols))

    def slope(t: pd.DataFrame) -> float:
        med = np.log(np.nanmedian(t[cols].fillna(np.inf).to_numpy(), axis=0).clip(1))
        return float(np.polyfit(x, med, 1)[0]) if np.isfinite(med).all() else np.nan

    draws = [slope(table.iloc[rng.integers(0, len(table), len(table))]) for _ in range(boot)]
    lo, hi = np.nanpercentile(draws, [2.5, 97.5])
    return {"slope": slope(table), "lo": lo, "hi": hi, "eps_fitted": len(cols)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument("--env", choices=tuple(ENV_DEFAULTS), default="short_corridor")
    parser.add_argument("--estimators", nargs="+", choices=tuple(THEORY), default=list(THEORY))
    parser.add_argument("--eps", type=float, nargs="+", help="the eps grid, largest first (default: per env)")
    parser.add_argument("--cap0", type=int, help="trajectories per run at eps_0; cap(eps) = cap0 r^3")
    parser.add_argument("--lrs", type=float, nargs="+", help="the step sizes tried per estimator")
    parser.add_argument("--seeds", type=int, default=16)
    parser.add_argument("--tune-seeds", type=int, default=4)
    parser.add_argument("--n", type=int, default=4, help="vpg/reinforce trajectories per iteration at eps_0")
    parser.add_argument("--n1", type=int, default=16, help="N1 at eps_0")
    parser.add_argument("--n2", type=int, default=4, help="N2 = m - 1 at eps_0")
    parser.add_argument("--bootstrap", type=int, default=2000)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--report-only", action="store_true", help="tabulate the runs in OUT, run nothing")
    args = parser.parse_args(argv)
    defaults = ENV_DEFAULTS[args.env]
    eps = sorted(args.eps or defaults["eps"], reverse=True)
    cap0, lrs = args.cap0 or defaults["cap0"], args.lrs or defaults["lrs"]
    ref = len(eps) // 2
    cap = [_up(cap0 * (eps[0] / e) ** 3) for e in eps]
    base = [f"env={args.env}", "algo/mirror=euclidean", "diagnostics=true", *defaults["extra"]]

    rows, chosen, curves = [], {}, {}
    for name in args.estimators:
        _, _, kind = THEORY[name]
        sched = [schedule(kind, eps[0] / e, args.n, args.n1, args.n2) for e in eps]
        common = [*base, f"algo={name}"]
        tune = [*common, *sched[ref], f"budget.trajectories={cap[ref]}", "seed=1000", f"num_seeds={args.tune_seeds}",
                f"sweep.lr=[{','.join(map(str, lrs))}]"]
        if args.report_only and not (args.out / "runs" / f"{name}_tune" / METRICS_FILE).is_file():
            continue
        frame = run_one(args.out / "runs" / f"{name}_tune", tune)
        stable = frame.groupby("lr").apply(stays_stable, include_groups=False)
        score = first_hits(frame, eps[ref]).fillna(cap[ref]).groupby("lr").median()
        score = score[stable[score.index].to_numpy()] if stable.any() else score
        best = float(score[score == score.min()].index.min())  # the CSV's float32 lr: back to the flag's value
        lr = min(lrs, key=lambda v: abs(v - best))
        chosen[name] = (lr, score.to_dict())
        # one run serves every eps when the schedule does not depend on eps (MPO)
        jobs = [("all", len(eps) - 1)] if kind == "one" else [(str(k), k) for k in range(len(eps))]
        for tag, k in jobs:
            overrides = [*common, *sched[k], f"budget.trajectories={cap[k]}", "seed=0", f"num_seeds={args.seeds}",
                         f"algo.lr={lr}"]
            path = args.out / "runs" / f"{name}_{tag}"
            if args.report_only and not (path / METRICS_FILE).is_file():
                continue
            frame = run_one(path, overrides)
            for j, e in enumerate(eps):
                if tag == "all" or j == k:
                    values = first_hits(frame, e, "value_exact")
                    for (lr_, seed), n in first_hits(frame, e).items():
                        rows.append({"estimator": name, "eps": e, "seed": seed, "n": n, "cap": cap[j],
                                     "value_at_hit": values[(lr_, seed)]})
            if tag == "all" or k == ref:
                curves[name] = frame[frame.trajectories <= cap[ref]]
    if not rows:
        sys.exit("sample_complexity.py: error: no runs in OUT to tabulate")
    hits = pd.DataFrame(rows)
    seconds = sum(float(p.read_text()) for p in (args.out / "runs").glob("*/seconds.txt"))
    _write(args, hits, chosen, curves, eps, ref, cap, lrs, base, seconds)


def _write(args, hits, chosen, curves, eps, ref, cap, lrs, base, seconds) -> None:
    rng = np.random.default_rng(0)
    table = []
    for name, group in hits.groupby("estimator", sort=False):
        f = fit(group, args.bootstrap, rng)
        at_ref = group[group.eps == eps[ref]].n
        q1, med, q3 = np.nanpercentile(at_ref.fillna(np.inf), [25, 50, 75])
        reached = " ".join(f"{int(g.n.notna().sum())}" for _, g in group.groupby("eps", sort=True)[["n"]])
        theory, source, _ = THEORY[name]
        table.append({"estimator": name, "theory": source, "theory_exponent": theory, **f,
                      "n_ref_median": med, "n_ref_q1": q1, "n_ref_q3": q3, "reached": reached,
                      "error_ref_median": float(np.nanmedian(curves[name].estimate_error)) if name in curves
                      else np.nan, "value_ref_median": group[group.eps == eps[ref]].value_at_hit.median(),
                      "lr": chosen[name][0]})
    table = pd.DataFrame(table)
    out = args.out
    write_csv(hits, out / "hits.csv")
    write_csv(table, out / "table1.csv")

    def num(v, fmt="{:,.0f}"):
        return "inf" if np.isinf(v) else ("-" if np.isnan(v) else fmt.format(v))

    md = [(f"| estimator | theory | fitted exponent of 1/eps [95% CI] | eps fitted | N at eps = {eps[ref]:g}: "
          f"median [IQR] | seeds reaching eps = {' '.join(f'{e:g}' for e in sorted(eps))} | "
          "median \\|G - grad J\\|^2 at eps_ref | J(theta) at the eps_ref hit: median | lr |"),
          "|---|---|---|---|---|---|---|---|---|"]
    tex = [r"\begin{tabular}{llrrr}", r"\toprule",
           rf"estimator & theory & fitted exponent & 95\% CI & $N(\epsilon={eps[ref]:g})$ \\", r"\midrule"]
    for r in table.itertuples():
        md.append(f"| {r.estimator} | {r.theory} | {num(r.slope, '{:.2f}')} [{num(r.lo, '{:.2f}')}, "
                  f"{num(r.hi, '{:.2f}')}] | {r.eps_fitted}/{len(eps)} | {num(r.n_ref_median)} [{num(r.n_ref_q1)}, "
                  f"{num(r.n_ref_q3)}] | {r.reached} (of {args.seeds}) | {num(r.error_ref_median, '{:.3g}')} | "
                  f"{num(r.value_ref_median, '{:.2f}')} | {r.lr:g} |")
        tex.append(f"{r.estimator.replace('_', chr(92) + '_')} & ${r.theory_exponent:.2f}$ & {num(r.slope, '{:.2f}')} "
                   f"& [{num(r.lo, '{:.2f}')}, {num(r.hi, '{:.2f}')}] & {num(r.n_ref_median)} \\\\")
    tex += [r"\bottomrule", r"\end{tabular}", ""]
    write_text(out / "table1.md", "\n".join(md) + "\n")
    write_text(out / "table1.tex", "\n".join(tex))

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name, group in hits.groupby("estimator", sort=False):
        stats = group.groupby("eps").n.apply(lambda s: pd.Series(np.nanpercentile(s.fillna(np.inf), [25, 50, 75])))
        stats = stats.unstack().replace(np.inf, np.nan)
        line, = ax.plot(1 / stats.index, stats[1], "o-", label=name)
        ax.fill_between(1 / stats.index, stats[0], stats[2], color=line.get_color(), alpha=0.15)
    ax.set(xscale="log", yscale="log", xlabel="1 / eps", ylabel="trajectories until ||grad J|| <= eps",
           title=f"{args.env}: median and IQR over {args.seeds} seeds")
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "sample_complexity.png", dpi=120)
    plt.close(fig)

    variance = pd.concat([frame.groupby("iteration").agg(
        trajectories=("trajectories", "median"), error_median=("estimate_error", "median"),
        error_mean=("estimate_error", "mean")).reset_index().assign(estimator=name) for name, frame in curves.items()])
    write_csv(variance[["estimator", "iteration", "trajectories", "error_median", "error_mean"]], out / "variance.csv")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for name, curve in variance.groupby("estimator", sort=False):
        smooth = curve.error_median.rolling(SMOOTH, center=True, min_periods=1).median()
        axes[0].plot(curve.iteration, smooth, label=name, lw=1.2)
        axes[1].plot(curve.trajectories, smooth, label=name, lw=1.2)
    for ax, x in zip(axes, ("iteration", "trajectories"), strict=True):
        ax.set(yscale="log", xlabel=x, ylabel=f"||G_t - grad J(theta_t)||^2 (median over seeds, {SMOOTH}-iteration "
               "rolling median)")
    axes[0].set_xscale("log")
    axes[0].legend(fontsize=8, ncol=2)
    fig.suptitle(f"{args.env}: estimator error at an equal budget of {cap[ref]:,} trajectories per run "
                 f"(eps = {eps[ref]:g}'s batches and lrs)")
    fig.tight_layout()
    fig.savefig(out / "variance.png", dpi=120)
    plt.close(fig)

    device = jax.devices()[0]
    readme = [f"# Empirical Table 1 on {args.env}", "",
              f"- command: `{shlex.join(['python', *[a for a in sys.argv if a != '--report-only']])}`",
              (f"- machine: {bench_ppo_peer.cpu_name()}, {os.cpu_count()} cores, JAX on {device.device_kind}; the "
               f"runs took {seconds:,.0f} s in all (compiles included)"),
              f"- common overrides: `{shlex.join(base)}`",
              (f"- eps grid: {', '.join(f'{e:g}' for e in eps)}; eps_ref = {eps[ref]:g}; caps (trajectories per run): "
              f"{', '.join(f'{c:,}' for c in cap)}"),
              (f"- evaluation seeds 0..{args.seeds - 1}; tuning seeds 1000..{999 + args.tune_seeds}; lrs tried: "
              f"{', '.join(f'{lr:g}' for lr in lrs)}"),
              (f"- batches at eps_0: vpg/reinforce {args.n}, N1 {args.n1}, N2 = m - 1 = {args.n2} "
              "(schedules in scripts/sample_complexity.py)"),
              "- tuning (median N(eps_ref) per lr, cap counted where unreached): "
              + "; ".join(f"{k}: " + ", ".join(f"{lr:g} -> {v:,.0f}" for lr, v in s.items()) + f" (chose {lr0:g})"
                          for k, (lr0, s) in chosen.items()),
              "", ("Files: table1.md/.tex/.csv, hits.csv (every run's N(eps)), sample_complexity.png, variance.png/.csv."
                   " runs/ (every run's CSV) is not committed: the command above regenerates it."), ""]
    write_text(out / "README.md", "\n".join(readme))
    print("\n".join(md))


if __name__ == "__main__":
    main()
