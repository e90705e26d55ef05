"""Tables and learning curves from the metrics.csv files of many runs (``vrmpo-report``).

A configuration is one combination of the config columns (``CONFIG_COLUMNS``
present in the frame); its seeds are replicates. Curves are compared on a
common x grid (see ``x_grid``) on which each run is a step function: the value
at x is that of the latest iteration that had used at most x samples, so a
method with big batches is never credited early.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vrmpo.results import METRICS_FILE, atomic, read_runs, version, write_csv

CONFIG_COLUMNS = ("env", "backend", "algo", "form", "estimator", "gradient", "actor_loss", "mirror", "step_size", "p",
                  "lr", "gamma")
X_COLUMNS = ("trajectories", "env_steps", "iteration", "epoch")
NUM_POINTS = 100
FLOAT_FORMAT = ".5g"  # tables and labels: p and lr are float32-rounded (0.1000000015 prints as 0.1)


def config_columns(frame: pd.DataFrame) -> list[str]:
    """The names in ``CONFIG_COLUMNS`` that are columns of ``frame``, in that order."""
    return [c for c in CONFIG_COLUMNS if c in frame]


def _run_keys(frame: pd.DataFrame) -> list[str]:
    return [*config_columns(frame), "seed"]


def _varying(frame: pd.DataFrame) -> list[str]:
    return [c for c in config_columns(frame) if frame[c].nunique(dropna=False) > 1]


def _telling(frame: pd.DataFrame, columns: Sequence[str]) -> list[str]:
    """``columns`` less those that the earlier ones determine (the estimator of an algo preset),
    so that labels stay short."""
    kept: list[str] = []
    for c in columns:
        if not kept or frame.groupby(kept, dropna=False)[c].nunique(dropna=False).max() > 1:
            kept.append(c)
    return kept


def _hue(frame: pd.DataFrame, panel: str) -> list[str]:
    return _telling(frame, [c for c in _varying(frame) if c != panel])


def _fmt(value: object) -> str:
    return f"{value:{FLOAT_FORMAT}}" if isinstance(value, float) else str(value)


def _se(std: pd.Series, n: pd.Series) -> np.ndarray:
    """std(ddof=1) / sqrt(n); 0 for one sample (there is no spread to estimate), NaN for none."""
    return np.where(n > 1, std / np.sqrt(np.maximum(n, 1)), np.where(n == 1, 0.0, np.nan))


def _run_ok(frame: pd.DataFrame, metric: str) -> pd.Series:
    """Per row: whether its run (config and seed) has a finite ``metric`` at every iteration and, where the
    frame has a ``status`` column, did not diverge."""
    finite = pd.Series(np.isfinite(frame[metric].to_numpy(float)), index=frame.index)
    if "status" in frame:
        finite &= frame["status"].ne("diverged")
    return finite.groupby([frame[k] for k in _run_keys(frame)], dropna=False).transform("all")


def x_grid(frame: pd.DataFrame, x: str = "trajectories", num_points: int = NUM_POINTS) -> np.ndarray:
    """The common grid of every run in ``frame``: ``num_points`` evenly spaced x values from the
    smallest first x of any run to the largest x that every run reaches (the smallest last x).

    For an integer x column the values are floored and deduplicated, which leaves every step
    function's values unchanged and keeps the grid in whole samples.
    """
    by = frame.groupby(_run_keys(frame), dropna=False)[x]
    start, stop = by.min().min(), by.max().min()
    grid = np.linspace(start, max(start, stop), num_points)
    if pd.api.types.is_integer_dtype(frame[x]):
        grid = np.floor(grid).astype(np.int64)
    return np.unique(grid)


def on_grid(frame: pd.DataFrame, metric: str, x: str = "trajectories",
            num_points: int = NUM_POINTS) -> pd.DataFrame:
    """Each run (config and seed) of ``frame`` resampled onto ``x_grid(frame, x, num_points)``.

    The value at a grid x is that of the run's latest iteration with x_i <= x; a run has no row
    at grid points before its first x. The grid is shared by the whole frame, so pass one env at
    a time when budgets differ. Returns the config columns, ``seed``, ``x`` and ``metric``.
    """
    keys = _run_keys(frame)
    if frame.duplicated([*keys, x]).any():
        raise ValueError(f"a run (config and seed) has two rows at one {x}: is it in two metrics.csv files?")
    grid = x_grid(frame, x, num_points)
    pieces = []
    for key, run in frame.sort_values(x).groupby(keys, dropna=False):
        idx = np.searchsorted(run[x].to_numpy(), grid, side="right") - 1
        has = idx >= 0
        pieces.append(pd.DataFrame(dict(zip(keys, key)) | {
            x: grid[has], metric: run[metric].to_numpy()[idx[has]]}))
    return pd.concat(pieces, ignore_index=True)


def curves(frame: pd.DataFrame, metric: str, x: str = "trajectories",
           num_points: int = NUM_POINTS) -> pd.DataFrame:
    """The across-seed curve of ``metric`` on the common grid (see ``on_grid``).

    Returns the config columns, ``x``, ``mean``, ``se`` (std(ddof=1)/sqrt(n), 0 when n == 1) and
    ``n``, the number of runs with a finite value at that x (none before a run's first x).
    """
    grid = on_grid(frame, metric, x, num_points)
    grid = grid[np.isfinite(grid[metric].to_numpy(float))]
    stats = (grid.groupby([*config_columns(frame), x], dropna=False)[metric]
             .agg(["mean", "std", "count"]).reset_index().rename(columns={"count": "n"}))
    stats["se"] = _se(stats["std"], stats["n"])
    return stats.drop(columns="std")[[*config_columns(frame), x, "mean", "se", "n"]]


def _peak(clean: pd.DataFrame, metric: str, x: str) -> pd.DataFrame:
    """Per config of ``clean`` (finite runs only): max-average, its SE and x, and the mean of
    the mean curve, all over the grid points where every run of the config has a value."""
    keys = config_columns(clean)
    columns = [*keys, "max_average", "max_average_se", "max_average_x", "auc_mean"]
    if clean.empty:
        return pd.DataFrame(columns=columns)
    curve = curves(clean, metric, x)
    # Every run reaches the last grid point, so the largest n is the config's number of runs.
    full = curve[curve.n == curve.groupby(keys, dropna=False).n.transform("max")]
    peak = full.loc[full.groupby(keys, dropna=False)["mean"].idxmax()]
    auc = full.groupby(keys, dropna=False)["mean"].mean().rename("auc_mean").reset_index()
    peak = peak.rename(columns={"mean": "max_average", "se": "max_average_se", x: "max_average_x"})
    return peak.merge(auc, on=keys)[columns]


def summary(frame: pd.DataFrame, metric: str = "return_mean", final_window: float = 0.1,
            x: str = "trajectories") -> pd.DataFrame:
    """One row per config: the config columns, then

    ``seeds`` (runs), ``diverged`` (runs with status diverged or a non-finite ``metric``; every statistic
    below leaves them out), ``final_mean`` and ``final_se`` (each run's average over its last
    ceil(final_window * iterations) iterations, then mean and SE over runs), ``max_average``,
    ``max_average_se`` and ``max_average_x`` (the largest value of the across-seed mean curve on
    the common x grid of the finite runs, its SE and where it is), and ``auc_mean`` (the mean of
    that curve over the grid: area under the curve per unit x). The curve statistics use only
    grid points where every finite run of the config has a value. NaN where no run is finite.
    """
    keys = config_columns(frame)
    runs = frame.assign(ok=_run_ok(frame, metric)).sort_values("iteration")
    by = runs.groupby(_run_keys(frame), dropna=False)
    # round() keeps float noise (0.55 * 100 = 55.00000000000001) from adding an iteration.
    window = np.maximum(1, np.ceil(np.round(final_window * by[metric].transform("size"), 6)))
    per_run = (runs[by.cumcount(ascending=False) < window].groupby(_run_keys(frame), dropna=False)
               .agg(final=(metric, "mean"), ok=("ok", "first")).reset_index())
    per_run["diverged"] = ~per_run.ok
    per_run["final"] = per_run.final.where(per_run.ok)
    table = (per_run.groupby(keys, dropna=False)
             .agg(seeds=("ok", "size"), diverged=("diverged", "sum"), final_mean=("final", "mean"),
                  std=("final", "std"), n=("final", "count")).reset_index())
    table["final_se"] = _se(table["std"], table["n"])
    table = table[[*keys, "seeds", "diverged", "final_mean", "final_se"]]
    return table.merge(_peak(runs[runs.ok].drop(columns="ok"), metric, x), on=keys, how="left")


def diverged(frame: pd.DataFrame, metric: str = "return_mean") -> pd.DataFrame:
    """The runs that ``summary`` counts as diverged: their config columns, ``seed`` and ``last_iteration``
    (the last one in the CSV: a diverged run stops there)."""
    gone = frame[~_run_ok(frame, metric)]
    return gone.groupby(_run_keys(frame), dropna=False).iteration.max().rename("last_iteration").reset_index()


def best(table: pd.DataFrame, over: str = "lr", stat: str = "final_mean") -> pd.DataFrame:
    """For each combination of the config columns other than ``over``, the row of ``table`` (a
    ``summary``) with the largest ``stat`` over the values of ``over``; rows with a NaN ``stat``
    are ignored and ties go to the first row. Returns those rows, with the columns of ``table``."""
    if over not in table:
        raise ValueError(f"no column {over!r} to choose over")
    rest = [c for c in config_columns(table) if c != over]
    ranked = table.dropna(subset=[stat]).sort_values(stat, ascending=False, kind="stable")
    return (ranked.drop_duplicates(rest) if rest else ranked.head(1)).sort_index()


def write_tables(table: pd.DataFrame, stem: str | os.PathLike) -> list[Path]:
    """Writes ``table`` as ``stem.md`` (Markdown), ``stem.tex`` (a booktabs LaTeX tabular) and
    ``stem.csv``, each atomically; floats are printed to 5 significant digits in .md and .tex.
    Returns the three paths."""
    stem = Path(stem)
    md, tex, csv = (stem.with_name(stem.name + suffix) for suffix in (".md", ".tex", ".csv"))
    for path, text in ((md, table.to_markdown(index=False, floatfmt=FLOAT_FORMAT) + "\n"),
                       (tex, table.to_latex(index=False, escape=True, float_format=f"%{FLOAT_FORMAT}"))):
        with atomic(path) as tmp:
            tmp.write_text(text)
    return [md, tex, write_csv(table, csv)]


def plot_curves(curve_frame: pd.DataFrame, path: str | os.PathLike, panel: str = "env",
                hue: Sequence[str] | None = None, x: str = "trajectories",
                ylabel: str = "return_mean", band: str = "se") -> Path:
    """Plots a ``curves`` frame: one subplot per value of ``panel``, one line per combination of
    the ``hue`` columns (default: the config columns that vary, other than ``panel`` and those
    that the others determine), the mean with a shaded mean +- SE band (``band="std"``: +- the
    standard deviation over seeds, as the paper's Figure 3). Saves a PNG at ``path`` atomically
    and returns the path."""
    hue = _hue(curve_frame, panel) if hue is None else list(hue)
    if curve_frame.duplicated([panel, *hue, x]).any():
        raise ValueError(f"hue {hue} does not tell the configs of a panel apart; add the columns that vary")
    panels = list(curve_frame.groupby(panel, dropna=False))
    ncols = min(len(panels), 3)
    nrows = -(-len(panels) // ncols)
    fig = Figure(figsize=(5.5 * ncols, 4 * nrows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False).flat
    for (value, frame), ax in zip(panels, axes):  # panels first: zip then takes no extra axis
        for key, line in (frame.groupby(hue, dropna=False) if hue else [((), frame)]):
            line = line.sort_values(x)
            label = ", ".join(f"{c}={_fmt(v)}" for c, v in zip(hue, key))
            half = line["se"] * (np.sqrt(line["n"]) if band == "std" else 1.0)
            ax.plot(line[x], line["mean"], label=label or None)
            ax.fill_between(line[x], line["mean"] - half, line["mean"] + half, alpha=0.2)
        ax.set(title=f"{panel}={_fmt(value)}", xlabel=x, ylabel=ylabel)
        if hue:
            ax.legend(fontsize=8)
    for ax in axes:  # what zip left: the unused cells of the last row
        ax.set_visible(False)
    fig.tight_layout()
    path = Path(path)
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=130, format="png")
    return path


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        """One line on stderr and status 2, without argparse's usage lines."""
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> _Parser:
    parser = _Parser(
        prog="vrmpo-report",
        description="Summarises every metrics.csv under RUNS_DIR: writes summary.{md,tex,csv} (one row "
                    "per config: seeds, diverged runs, final mean, max-average and area under the mean "
                    "curve, with standard errors over seeds), best.{md,tex,csv} (the best value of "
                    "--best-over for each remaining config, by final mean) and curves.png (mean +- SE "
                    "over seeds, one panel per env).",
        epilog="Each run is a step function of x (the value of the latest iteration that had used at "
               f"most x samples) on a grid of {NUM_POINTS} points, per env, from the smallest first x to the "
               "largest x that every run reaches. max-average: the largest value of the across-seed mean "
               "curve on that grid. Runs with status diverged or a non-finite metric are counted as diverged, "
               "left out, and listed in diverged.{md,tex,csv}.")
    parser.add_argument("runs_dir", metavar="RUNS_DIR", type=Path,
                        help="directory searched recursively for metrics.csv files")
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    parser.add_argument("--out", metavar="DIR", type=Path,
                        help="where the tables and the plot go (default: RUNS_DIR/report)")
    parser.add_argument("--metric",
                        help="numeric metrics.csv column to summarise (default: each form's own: "
                             "eval_return_mean for the epoch forms (Algorithm 3, TD3/DDPG, PPO/TRPO), "
                             "value_exact for trajectory runs on an env with a closed-form J, else return_mean)")
    parser.add_argument("--x", choices=X_COLUMNS,
                        help="x axis of the curves, max-average and area (default: env_steps for the epoch "
                             "forms, trajectories for the trajectory form)")
    parser.add_argument("--final-window", type=float, default=0.1, metavar="FRACTION",
                        help="final mean: average over this last fraction of each run's iterations, "
                             "in (0, 1] (default: %(default)s)")
    parser.add_argument("--best-over", choices=[*CONFIG_COLUMNS, "none"], default="lr", metavar="COLUMN",
                        help=f"config column ({', '.join(CONFIG_COLUMNS)}) whose best value (largest "
                             "final mean) is picked for each combination of the others; none: no best "
                             "table, every config plotted (default: %(default)s)")
    return parser


def per_env(frame: pd.DataFrame, fn: Callable[[pd.DataFrame], pd.DataFrame]) -> pd.DataFrame:
    """``fn`` on each env on its own, so that each env gets its own x grid (budgets differ)."""
    return pd.concat([fn(runs) for _, runs in frame.groupby("env", dropna=False)], ignore_index=True)


# Each form's own metric and x by default: the epoch forms (Algorithm 3, TD3/DDPG, PPO/TRPO) are scored by
# their evaluation episodes over env steps; the trajectory form by J where the env has a closed form, else by
# the iteration's sampled returns, over trajectories.
EPOCH_DEFAULTS = ("eval_return_mean", "env_steps")
NOISY = {"return_mean": "the mean of one iteration's sampled returns"}


def families(frame: pd.DataFrame, metric: str | None, x: str | None) -> list[tuple[str, pd.DataFrame, str, str]]:
    """The runs split into the trajectory and the epoch forms (their metrics differ), each with the metric and x
    it is reported on: (name, rows, metric, x) for each family present."""
    epoch = frame["form"].ne("trajectory") if "form" in frame else pd.Series(False, index=frame.index)
    out = []
    for name, rows in (("trajectory", frame[~epoch]), ("epoch", frame[epoch])):
        if rows.empty:
            continue
        rows = rows.dropna(axis=1, how="all")  # the other family's columns
        if name == "epoch":
            default_metric, default_x = EPOCH_DEFAULTS
        else:
            default_metric, default_x = ("value_exact" if "value_exact" in rows else "return_mean"), "trajectories"
        out.append((name, rows, metric or default_metric, x or default_x))
    return out


def policies(root: Path, keys: Sequence[str]) -> pd.DataFrame:
    """Where each configuration's saved policies are: one row per configuration (``keys``) with the
    ``policy.npz`` files (relative to ``root``, ';'-joined) of the runs that trained it."""
    from vrmpo.saved_policy import POLICY_FILE

    rows = []
    for metrics in sorted(Path(root).rglob(METRICS_FILE)):
        if (metrics.parent / POLICY_FILE).is_file():
            frame = pd.read_csv(metrics, usecols=lambda c: c in keys)
            for config in frame.drop_duplicates().to_dict("records"):
                rows.append({**config, "policies": os.path.relpath(metrics.parent / POLICY_FILE, root)})
    if not rows:
        return pd.DataFrame(columns=[*keys, "policies"])
    table = pd.DataFrame(rows)
    present = [k for k in keys if k in table]
    return table.groupby(present, dropna=False, sort=True).policies.agg(";".join).reset_index()


def main(argv: Sequence[str] | None = None) -> None:
    parser = _parser()
    args = parser.parse_args(argv)
    if not 0 < args.final_window <= 1:
        parser.error(f"--final-window must be in (0, 1], got {args.final_window}")
    if not args.runs_dir.is_dir():
        parser.error(f"{args.runs_dir} is not a directory")
    try:
        frame = read_runs(args.runs_dir)
    except FileNotFoundError as error:
        parser.error(str(error))
    parts = families(frame, args.metric, args.x)
    for name, rows, metric, x in parts:
        numeric = [c for c in rows if pd.api.types.is_numeric_dtype(rows[c]) and c not in CONFIG_COLUMNS]
        for column in (metric, x):
            if column not in numeric:
                where = f" of the {name}-form runs" if len(parts) > 1 else ""
                parser.error(f"no numeric column {column!r} in the metrics.csv files{where}; "
                             f"there are {', '.join(numeric)}")
    out = args.out or args.runs_dir / "report"
    for name, rows, metric, x in parts:
        if len(parts) > 1:
            print(f"{name}-form runs ({', '.join(sorted(rows.algo.unique()))}): {metric} over {x}")
        _report(parser, args, rows, metric, x, out / name if len(parts) > 1 else out)


def _report(parser, args, frame: pd.DataFrame, metric: str, x: str, out: Path) -> None:
    """The tables, the plot and the printed summary of one family of runs (``families``)."""
    try:
        table = per_env(frame, lambda runs: summary(runs, metric, args.final_window, x))
    except ValueError as error:
        parser.error(str(error))
    written = write_tables(table, out / "summary")
    gone = diverged(frame, metric)
    if not gone.empty:
        written += write_tables(gone, out / "diverged")
    shown = table
    over = args.best_over
    if over != "none" and over in table and table[over].nunique(dropna=False) > 1:
        shown = best(table, over)
        written += write_tables(shown, out / "best")
    keys = config_columns(frame)
    finite = frame[_run_ok(frame, metric)]
    if not finite.empty:  # else every run diverged: nothing to plot
        curve = per_env(finite, lambda runs: curves(runs, metric, x)).merge(shown[keys], on=keys)
        # hue from every config, not just the best: the best lr of each p is worth a label.
        written.append(plot_curves(curve, out / "curves.png", hue=_hue(table, "env"), x=x, ylabel=metric))
    saved = policies(args.runs_dir, keys)
    if not saved.empty:
        text = saved.to_markdown(index=False, floatfmt=FLOAT_FORMAT)
        with atomic(out / "policies.md") as tmp:
            tmp.write_text(text + "\n")
        written.append(out / "policies.md")
    for path in written:
        print(f"wrote {path}")
    columns = ["env", *_hue(table, "env")]
    stats = ["seeds", "diverged", "final_mean", "final_se", "max_average", "max_average_se", "auc_mean"]
    print(shown[columns + stats].to_string(index=False, float_format=lambda v: f"{v:{FLOAT_FORMAT}}"))
    if not gone.empty:
        print(f"{len(gone)} diverged runs (left out above):")
        named = [c for c in ("env", "algo", "p", "lr", *_varying(gone)) if c in gone]
        print(gone[list(dict.fromkeys(named)) + ["seed", "last_iteration"]].to_string(
            index=False, float_format=lambda v: f"{v:{FLOAT_FORMAT}}"))
    if not saved.empty:
        shown_saved = saved[[c for c in ["env", *_hue(table, "env"), "policies"] if c in saved]]
        print(f"saved policies (vrmpo-eval RUN_DIR plays them):\n{shown_saved.to_string(index=False)}")
    if metric in NOISY:
        print(f"note: {metric} is {NOISY[metric]}, so its max-average, the largest point of a noisy mean curve, "
              f"is biased upward by that noise; final_mean averages it over the final window instead")


if __name__ == "__main__":  # python -m vrmpo.report, as the vrmpo-report script
    main()
