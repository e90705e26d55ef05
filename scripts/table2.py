"""Table 2 and Figure 3 of the paper: every algorithm on every env for one budget and number of seeds.

    python scripts/table2.py --envs hopper walker2d --env-steps 1000000 --seeds 10 --out results/table2
    python scripts/table2.py --envs pendulum --env-steps 2000 --seeds 2 --out /tmp/t2 \\
        --override algo.epoch_steps=500 --override ppo:algo.rollout_steps=250 ...

Each (env, algo) runs the seeds it is missing as one ``vrmpo-train`` run (those seeds vmapped in
one program), written to ``OUT/runs/<env>_<algo>_seeds<first>-<last>/metrics.csv`` with the run's
overrides beside it in ``overrides.txt``. Seeds that some CSV there already holds are not run again,
so a killed sweep resumes where it stopped (a cell cut off mid-run goes on from its last
checkpoint, if its run dir is still there and its envs are stepped by MJX), several processes can
share one OUT (give each its own --envs/--algos), and a later call with more --seeds adds only the
new ones. A run made with other overrides (budget, settings) is refused rather than mixed in.
``--override [ALGO:]KEY=VALUE`` adds a Hydra override for every algo, or only for ALGO
(``ppo:budget.env_steps=3000000`` gives PPO its own budget). ``--report-only`` skips running. Then, from the CSVs:

- ``table2.md`` / ``table2.tex``: env x algo, the max-average return (the paper's statistic: the
  largest value over epochs of the across-seed mean of the evaluation return) and the final return
  (the last epoch's, mean +- std over seeds), the best algo per env in bold, and below it each
  cell's budget (env steps per seed) and seeds;
- ``ranking.md``: per env, the algos in order of max-average return, here and in the paper's Table 2
  (restricted to the same algos), and VRMPO's place in each;
- ``figure3.png``: the evaluation return against env steps, mean +- std over seeds, one panel per env;
- ``README.md``: the command, the machine, the budget and the seeds.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pandas as pd
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException

from vrmpo import envs, report, train
from vrmpo.cli import _conf_dir, one_line
from vrmpo.config import ConfigError, from_hydra
from vrmpo.results import METRICS_FILE, cpu_name, read_runs, write_text

ALGOS = ("vrmpo", "td3", "ddpg", "ppo", "trpo")  # Table 2's columns
ENVS = ("walker2d", "halfcheetah", "reacher", "hopper", "inverted_double_pendulum", "inverted_pendulum")
METRIC, X = "eval_return_mean", "env_steps"
BACKENDS = {"mjx": "brax's MJX ports of the tasks", "gymnasium": "Gymnasium's v5 tasks on native MuJoCo"}
# The paper's Table 2 (max-average return over 500 epochs of 5000 steps, Gym -v2 tasks, 10 seeds), quoted
# only to compare rankings: MJX physics differ, so the values are not comparable with ours.
PAPER = pd.DataFrame(
    {"vrmpo": [5251.83, 16095.51, -0.49, 3751.43, 9359.82, 1000.00],
     "td3": [4887.85, 11781.07, -1.47, 3482.06, 9248.27, 1000.00],
     "ddpg": [5795.13, 8616.29, -1.55, 3558.69, 6958.42, 907.81],
     "ppo": [3905.99, 3542.60, -0.44, 3609.65, 9045.86, 1000.00],
     "trpo": [3636.59, 3325.23, -0.66, 3578.06, 9151.56, 1000.00]}, index=list(ENVS))


def overrides_for(algo: str, items: list[str]) -> list[str]:
    """The ``--override`` items that apply to ``algo``: plain ones, and ``algo:``-prefixed ones unprefixed."""
    out = []
    for item in items:
        head, sep, rest = item.partition(":")
        if not sep or "=" in head:
            out.append(item)
        elif head == algo:
            out.append(rest)
    return out


def _overrides(args, env: str, algo: str) -> list[str]:
    """The run's Hydra overrides, seeds apart."""
    backend = [] if args.env_backend == "mjx" else [f"env.backend={args.env_backend}"]  # mjx: the configs' default
    return [f"env={env}", f"algo={algo}", *backend, f"budget.env_steps={args.env_steps}",
            *overrides_for(algo, args.override)]


def _blocks(seeds: list[int]) -> list[list[int]]:
    """Runs of consecutive seeds: [0, 1, 3] -> [[0, 1], [3]]."""
    out: list[list[int]] = []
    for s in seeds:
        if out and s == out[-1][-1] + 1:
            out[-1].append(s)
        else:
            out.append([s])
    return out


def cell_runs(root: Path, env: str, algo: str) -> list[Path]:
    return sorted(p for p in (root / "runs").glob(f"{env}_{algo}_seeds*") if (p / METRICS_FILE).is_file())


def run_all(args) -> list[Path]:
    runs = []
    wanted = list(range(args.seed, args.seed + args.seeds))
    for env in args.envs:
        for algo in args.algos:
            overrides = _overrides(args, env, algo)
            have = set()
            for path in cell_runs(args.out, env, algo):
                made = (path / "overrides.txt").read_text().split("\n")[0]
                if made != shlex.join(overrides):
                    sys.exit(f"table2.py: error: {path} was made with `{made}`, not `{shlex.join(overrides)}`; "
                             f"use another --out")
                have |= set(pd.read_csv(path / METRICS_FILE, usecols=["seed"]).seed.unique().tolist())
                runs.append(path)
            missing = [s for s in wanted if s not in have]
            if not missing:
                print(f"{env}/{algo}: seeds {wanted[0]}..{wanted[-1]} are in {args.out / 'runs'}, kept")
            for block in [] if args.report_only else _blocks(missing):
                out = args.out / "runs" / f"{env}_{algo}_seeds{block[0]}-{block[-1]}"
                try:
                    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
                        # resume=true: a cell killed after a checkpoint goes on from it when called again
                        # (host-stepped envs keep no checkpoint: such a cell starts again)
                        resume = [] if args.env_backend in envs.HOST_BACKENDS else ["resume=true"]
                        cfg = compose("config", overrides=[*overrides, f"seed={block[0]}", f"num_seeds={len(block)}",
                                                           *resume])
                    run = from_hydra(cfg)
                    if run.algo.form == "trajectory":
                        raise ConfigError(f"algo={algo} on env={env} is a trajectory method; Table 2 needs "
                                          f"continuous actions")
                    train.run(run, out)
                except (ConfigError, HydraException) as error:
                    sys.exit(f"table2.py: error: {env}/{algo}: {one_line(error)}")
                write_text(out / "overrides.txt", shlex.join(overrides) + "\n")
                runs.append(out)
    return runs


def tables(frame: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(max-average, final) as env x algo frames of numbers, and the cells as text. Each cell's max-average is
    over its own budget: cells of one env may have run different budgets (table2_cpu.sh)."""
    summary = pd.concat([report.summary(runs.dropna(axis=1, how="all"), METRIC, x=X)
                         for _, runs in frame.groupby(["env", "algo"])],
                        ignore_index=True)
    last = frame[frame.epoch == frame.groupby(["env", "algo"]).epoch.transform("max")]
    final = last.groupby(["env", "algo"])[METRIC].agg(["mean", "std"])
    peak = summary.set_index(["env", "algo"])["max_average"]
    return peak.unstack("algo"), final


def _layout(cells: pd.DataFrame, algos, envs, bold=None) -> tuple[str, str]:
    """env x algo text cells (``bold``: env -> algo) as a Markdown table and a LaTeX tabular."""
    cols = [a for a in algos if a in cells.columns]
    rows_md, rows_tex = [], []
    for env in [e for e in envs if e in cells.index]:
        md, tex = [env], [env.replace("_", r"\_")]
        for algo in cols:
            cell = "-" if pd.isna(cells.loc[env, algo]) else cells.loc[env, algo]
            strong = bold is not None and algo == bold.get(env)
            md.append(f"**{cell}**" if strong else cell)
            cell = cell.replace("±", "$\\pm$").replace(" x ", " $\\times$ ")
            tex.append(f"\\textbf{{{cell}}}" if strong else cell)
        rows_md.append("| " + " | ".join(md) + " |")
        rows_tex.append(" & ".join(tex) + r" \\")
    head = "| env | " + " | ".join(cols) + " |\n|" + "---|" * (len(cols) + 1)
    table_tex = ("\\begin{tabular}{l" + "r" * len(cols) + "}\n\\toprule\n"
                 + " & ".join(["Environment", *[c.upper() for c in cols]]) + r" \\" + "\n\\midrule\n"
                 + "\n".join(rows_tex) + "\n\\bottomrule\n\\end{tabular}\n")
    return head + "\n" + "\n".join(rows_md) + "\n", table_tex


def markdown(peak: pd.DataFrame, final: pd.DataFrame, budget: pd.DataFrame, algos, envs) -> tuple[str, str]:
    """The Table-2 layout, then each cell's budget, as Markdown and as LaTeX tabulars."""
    cells = peak.copy().astype(object)
    for env in peak.index:
        for algo in peak.columns:
            value = peak.loc[env, algo]
            mean, std = final.loc[(env, algo)] if (env, algo) in final.index else (np.nan, np.nan)
            cells.loc[env, algo] = (np.nan if pd.isna(value) else
                                    f"{value:.2f} ({mean:.2f} ± {0.0 if np.isnan(std) else std:.2f})")
    best = {env: peak.loc[env].astype(float).idxmax() for env in peak.index if peak.loc[env].notna().any()}
    table_md, table_tex = _layout(cells, algos, envs, best)
    size = budget.apply(lambda r: f"{int(r.env_steps):,} x {int(r.seeds)}", axis=1).unstack("algo")
    budget_md, budget_tex = _layout(size, algos, envs)
    return (f"{table_md}\nBudget of each cell: env steps per seed x seeds.\n\n{budget_md}",
            f"{table_tex}\n% env steps per seed x seeds\n{budget_tex}")


def _order(row: pd.Series) -> str:
    """Algos best first; equal values share a place: "vrmpo = td3 > ddpg"."""
    row = row.dropna().sort_values(ascending=False)
    text = ""
    for i, (algo, value) in enumerate(row.items()):
        text += algo if i == 0 else (f" = {algo}" if np.isclose(value, row.iloc[i - 1]) else f" > {algo}")
    return text


def _rank(row: pd.Series, algo: str) -> str:
    """``algo``'s place among the algos present in ``row``, ties sharing the better place: "2 of 5"."""
    row = row.dropna()
    if algo not in row.index:
        return "-"
    return f"{int((row > row[algo] + 1e-9 * abs(row[algo])).sum()) + 1} of {len(row)}"


def ranking(peak: pd.DataFrame, algos) -> str:
    """Per env, the order of max-average returns here and in the paper (over the same algos), and VRMPO's place."""
    lines = ["| env | here (max-average, best first) | paper, the same algos | VRMPO here | VRMPO in the paper |",
             "|---|---|---|---|---|"]
    for env in peak.index:
        ours = peak.loc[env, [a for a in algos if a in peak.columns]].astype(float)
        paper = PAPER.loc[env, ours.dropna().index] if env in PAPER.index else pd.Series(dtype=float)
        lines.append(f"| {env} | {_order(ours)} | {_order(paper) or '-'} | {_rank(ours, 'vrmpo')} | "
                     f"{_rank(paper, 'vrmpo')} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument("--envs", nargs="+", default=list(ENVS), help="env config names (default: Table 2's)")
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), help="algo config names (default: %(default)s)")
    parser.add_argument("--env-steps", type=int, default=1_000_000, help="budget per run (default: %(default)s)")
    parser.add_argument("--seeds", type=int, default=10, help="seeds per run, vmapped (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default: %(default)s)")
    parser.add_argument("--override", action="append", default=[], metavar="[ALGO:]KEY=VALUE",
                        help="a Hydra override for every algo, or for ALGO only; repeatable")
    parser.add_argument("--out", type=Path, default=Path("results/table2"), help="output dir (default: %(default)s)")
    parser.add_argument("--env-backend", choices=("mjx", "gymnasium"), default="mjx",
                        help="MuJoCo simulator: brax's MJX tasks or Gymnasium's v5 tasks on the host "
                             "(default: %(default)s)")
    parser.add_argument("--report-only", action="store_true", help="only tabulate the runs already in OUT")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    runs = run_all(args)
    if not runs:
        sys.exit(f"table2.py: error: no runs of these envs and algos under {args.out / 'runs'}")
    frame = pd.concat([read_runs(r) for r in runs], ignore_index=True)
    frame = frame[frame.seed.between(args.seed, args.seed + args.seeds - 1)]
    peak, final = tables(frame)
    budget = frame.groupby(["env", "algo"]).agg(env_steps=(X, "max"), seeds=("seed", "nunique"))
    table_md, table_tex = markdown(peak, final, budget, args.algos, args.envs)
    order = ranking(peak, args.algos)
    written = [write_text(args.out / "table2.md", table_md), write_text(args.out / "table2.tex", table_tex),
               write_text(args.out / "ranking.md", order)]
    curve = report.per_env(frame, lambda r: report.curves(r, METRIC, X))
    written.append(report.plot_curves(curve, args.out / "figure3.png", hue=["algo"], x=X, ylabel=METRIC,
                                      band="std"))
    device = jax.devices()[0]
    readme = (f"# Table 2 / Figure 3 run\n\n- command: `{shlex.join(['python', 'scripts/table2.py', *sys.argv[1:]])}`\n"
              f"- machine: {cpu_name()} ({os.cpu_count()} cores), {jax.device_count()} x "
              f"{device.device_kind} ({device.platform})\n- budget: {args.env_steps:,} env steps per run unless an "
              f"--override says otherwise (see the budget table)\n"
              f"- env backend: {args.env_backend} ({BACKENDS[args.env_backend]})\n"
              f"- seeds: {args.seed}..{args.seed + args.seeds - 1}\n- wall time of this call: "
              f"{time.perf_counter() - start:.0f} s (runs kept from earlier calls not included)\n\n"
              "Cells: max-average evaluation return over epochs (the largest across-seed mean; the paper's "
              "statistic), then in brackets the last epoch's mean ± std over seeds. Bold: the best per env.\n\n"
              + table_md + f"\n## Rankings against the paper's Table 2\n\nThe tasks here ({BACKENDS[args.env_backend]}) "
              "differ from the paper's Gym -v2 tasks, so only the orders compare (the paper's values are in "
              "scripts/table2.py, PAPER).\n\n" + order)
    written.append(write_text(args.out / "README.md", readme))
    for path in written:
        print(f"wrote {path}")
    print(table_md)


if __name__ == "__main__":
    main()
