"""Table 2 and Figure 3 of the paper: every algorithm on every env for one budget and number of seeds.

    python scripts/table2.py --envs hopper walker2d --env-steps 1000000 --seeds 10 --out results/table2
    python scripts/table2.py --envs pendulum --env-steps 2000 --seeds 2 --out /tmp/t2 \\
        --override algo.epoch_steps=500 --override ppo:algo.rollout_steps=250 ...

Each (env, algo) is one ``vrmpo-train`` run (all seeds vmapped in one program) written to
``OUT/runs/<env>_<algo>/metrics.csv``; a run whose CSV already exists is not run again, so a
killed sweep resumes where it stopped. ``--override [ALGO:]KEY=VALUE`` adds a Hydra override for
every algo, or only for ALGO. Then, from the CSVs:

- ``table2.md`` / ``table2.tex``: env x algo, the max-average return (the paper's statistic: the
  largest value over epochs of the across-seed mean of the evaluation return) and the final return
  (the last epoch's, mean +- std over seeds), the best algo per env in bold;
- ``figure3.png``: the evaluation return against env steps, mean +- std over seeds, one panel per env;
- ``README.md``: the command, the machine, the budget and the seeds.
"""

from __future__ import annotations

import argparse
import platform
import shlex
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pandas as pd
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException

from vrmpo import report, train
from vrmpo.cli import _conf_dir, one_line
from vrmpo.config import ConfigError, from_hydra
from vrmpo.results import METRICS_FILE, read_runs

ALGOS = ("vrmpo", "td3", "ddpg", "ppo", "trpo")  # Table 2's columns
ENVS = ("walker2d", "halfcheetah", "reacher", "hopper", "inverted_double_pendulum", "inverted_pendulum")
METRIC, X = "eval_return_mean", "env_steps"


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


def run_all(args) -> list[Path]:
    runs = []
    for env in args.envs:
        for algo in args.algos:
            out = args.out / "runs" / f"{env}_{algo}"
            runs.append(out)
            if (out / METRICS_FILE).is_file():
                print(f"{env}/{algo}: {out / METRICS_FILE} exists, kept")
                continue
            overrides = [f"env={env}", f"algo={algo}", f"seed={args.seed}", f"num_seeds={args.seeds}",
                         f"budget.env_steps={args.env_steps}", *overrides_for(algo, args.override)]
            try:
                with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
                    cfg = compose("config", overrides=overrides)
                run = from_hydra(cfg)
                if run.algo.form == "trajectory":
                    raise ConfigError(f"algo={algo} on env={env} is a trajectory method; Table 2 needs "
                                      f"continuous actions")
                train.run(run, out)
            except (ConfigError, HydraException) as error:
                sys.exit(f"table2.py: error: {env}/{algo}: {one_line(error)}")
    return runs


def tables(frame: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(max-average, final) as env x algo frames of numbers, and the cells as text."""
    summary = report.per_env(frame, lambda runs: report.summary(runs, METRIC, x=X))
    last = frame[frame.epoch == frame.groupby(["env", "algo"]).epoch.transform("max")]
    final = last.groupby(["env", "algo"])[METRIC].agg(["mean", "std"])
    peak = summary.set_index(["env", "algo"])["max_average"]
    return peak.unstack("algo"), final


def markdown(peak: pd.DataFrame, final: pd.DataFrame, algos, envs) -> tuple[str, str]:
    """The Table-2 layout as Markdown and as a LaTeX tabular: one row per env, one column per algo."""
    cols = [a for a in algos if a in peak.columns]
    rows_md, rows_tex = [], []
    for env in [e for e in envs if e in peak.index]:
        best = peak.loc[env, cols].astype(float).idxmax()
        md, tex = [env], [env.replace("_", r"\_")]
        for algo in cols:
            value = peak.loc[env, algo]
            mean, std = final.loc[(env, algo)] if (env, algo) in final.index else (np.nan, np.nan)
            cell = f"{value:.2f} ({mean:.2f} ± {0.0 if np.isnan(std) else std:.2f})"
            md.append(f"**{cell}**" if algo == best else cell)
            tcell = f"{value:.2f} ({mean:.2f} $\\pm$ {0.0 if np.isnan(std) else std:.2f})"
            tex.append(f"\\textbf{{{tcell}}}" if algo == best else tcell)
        rows_md.append("| " + " | ".join(md) + " |")
        rows_tex.append(" & ".join(tex) + r" \\")
    head = "| env | " + " | ".join(cols) + " |\n|" + "---|" * (len(cols) + 1)
    table_md = head + "\n" + "\n".join(rows_md) + "\n"
    table_tex = ("\\begin{tabular}{l" + "r" * len(cols) + "}\n\\toprule\n"
                 + " & ".join(["Environment", *[c.upper() for c in cols]]) + r" \\" + "\n\\midrule\n"
                 + "\n".join(rows_tex) + "\n\\bottomrule\n\\end{tabular}\n")
    return table_md, table_tex


def write_text(path: Path, text: str) -> Path:
    with report._atomic(path) as tmp:
        tmp.write_text(text)
    return path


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
    args = parser.parse_args(argv)
    start = time.perf_counter()
    runs = run_all(args)
    frame = pd.concat([read_runs(r) for r in runs], ignore_index=True)
    peak, final = tables(frame)
    table_md, table_tex = markdown(peak, final, args.algos, args.envs)
    written = [write_text(args.out / "table2.md", table_md), write_text(args.out / "table2.tex", table_tex)]
    curve = report.per_env(frame, lambda r: report.curves(r, METRIC, X))
    written.append(report.plot_curves(curve, args.out / "figure3.png", hue=["algo"], x=X, ylabel=METRIC,
                                      band="std"))
    device = jax.devices()[0]
    readme = (f"# Table 2 / Figure 3 run\n\n- command: `{shlex.join(['python', 'scripts/table2.py', *sys.argv[1:]])}`\n"
              f"- machine: {platform.processor() or platform.machine()}, {jax.device_count()} x "
              f"{device.device_kind} ({device.platform})\n- budget: {args.env_steps:,} env steps per run\n"
              f"- seeds: {args.seed}..{args.seed + args.seeds - 1}\n- wall time of this call: "
              f"{time.perf_counter() - start:.0f} s (runs kept from earlier calls not included)\n\n"
              "Cells: max-average evaluation return over epochs (the largest across-seed mean; the paper's "
              "statistic), then in brackets the last epoch's mean ± std over seeds. Bold: the best per env.\n\n"
              + table_md)
    written.append(write_text(args.out / "README.md", readme))
    for path in written:
        print(f"wrote {path}")
    print(table_md)


if __name__ == "__main__":
    main()
