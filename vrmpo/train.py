"""``build(run)`` and ``run(run, out_dir)``: the seeds x p x lr grid in one compiled, vmapped program,
for every form (``vrmpo.config.FORMS``): the trajectory methods (Algorithms 1/2, REINFORCE, VPG), Algorithm 3,
and the baselines TD3/DDPG and PPO/TRPO."""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from vrmpo import envs, policies
from vrmpo.algos import loop, pg
from vrmpo.algos.forms import EPOCH_FORMS
from vrmpo.config import ConfigError, RunConfig
from vrmpo.results import METRICS_FILE, tidy, tidy_epochs, write_csv


@dataclass(frozen=True)
class Grid:
    """The flattened seeds x p x lr grid: G members, each a key and HParams."""

    seeds: np.ndarray  # [G] int
    p: np.ndarray  # [G] float32
    lr: np.ndarray  # [G] float32
    gamma: float

    def __len__(self) -> int:
        return len(self.seeds)

    def keys(self) -> jax.Array:
        return jax.vmap(jax.random.key)(jnp.asarray(self.seeds))  # [G] typed keys

    def hparams(self) -> pg.HParams:
        return pg.HParams(jnp.asarray(self.lr), jnp.asarray(self.p),
                          jnp.full(len(self), self.gamma, jnp.float32))


def make_grid(run: RunConfig) -> Grid:
    rows = list(itertools.product(run.seeds, run.sweep_p, run.sweep_lr))
    seeds, p, lr = (np.asarray(c) for c in zip(*rows))
    return Grid(seeds.astype(np.int64), p.astype(np.float32), lr.astype(np.float32), run.env.gamma)


def build(run: RunConfig):
    """Returns (train, train_grid, static): see ``vrmpo.algos.pg.make_train`` and ``off_policy.make_train``."""
    try:
        env = envs.make(run.env.name, **run.env.options)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    static = run.static()
    if run.algo.form in EPOCH_FORMS:
        return (*EPOCH_FORMS[run.algo.form].make_train(static, env), static)
    try:
        policy = policies.make(run.env.policy, env, **run.env.policy_options)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"env.policy: {e}") from None
    exact = getattr(env, "exact_objective", None) if run.env.policy == "linear_softmax" else None
    return (*pg.make_train(static, env, policy, exact), static)


def run(run: RunConfig, out_dir: str | Path, echo=print) -> pd.DataFrame:
    """Trains the whole grid in one compiled program and writes ``out_dir/metrics.csv``.

    ``echo`` gets the "compiling" line, about 20 progress lines and the summary.
    """
    _, train_grid, static = build(run)
    grid = make_grid(run)
    by_epoch = run.algo.form in EPOCH_FORMS
    start = time.perf_counter()
    runs = (f"{len(grid)} runs ({run.num_seeds} seeds x {len(run.sweep_p)} p x {len(run.sweep_lr)} lr)")
    if by_epoch:
        echo(f"compiling {run.env.name}/{run.algo.name} ({run.algo.form} form; backend {envs.backend(run.env)}): "
             f"{runs}, {static.epochs} epochs of {static.steps_per_epoch} env steps "
             f"({static.iterations} iterations of {static.steps_per_iteration}) each")
    else:
        echo(f"compiling {run.env.name}/{run.algo.name}: {runs}, "
             f"{static.epochs * static.steps_per_epoch} iterations each")

    def progress(report: loop.Progress):
        steps = np.asarray(report.env_steps, np.int64)
        latest = np.nanmean(np.asarray(report.return_mean))
        elapsed = time.perf_counter() - start - compile_s
        if by_epoch:
            echo(f"  epoch {int(report.epoch)}/{static.epochs}, env steps {steps.mean():,.0f} per run "
                 f"({steps.sum() / max(elapsed, 1e-9):,.0f}/s in all), eval return {latest:.2f} "
                 f"(mean over runs), {elapsed:.1f}s")
            return
        iterations = static.epochs * static.steps_per_epoch
        done = int(report.epoch) * static.steps_per_epoch
        echo(f"  iteration {done}/{iterations} ({100 * done / iterations:.0f}%), "
             f"env steps {steps.sum():,} ({steps.mean():,.0f} per run), "
             f"latest return {latest:.2f} (mean over runs), {elapsed:.1f}s")

    compiled = jax.jit(lambda k, h: train_grid(k, h, progress)).lower(grid.keys(), grid.hparams()).compile()
    compile_s = time.perf_counter() - start
    metrics = jax.device_get(jax.block_until_ready(compiled(grid.keys(), grid.hparams())))
    run_s = time.perf_counter() - start - compile_s
    frame = to_frame(run, static, grid, metrics)
    path = write_csv(frame, Path(out_dir) / METRICS_FILE)
    echo(summary(run, frame, compile_s, run_s, path))
    return frame


def to_frame(run: RunConfig, static, grid: Grid, metrics) -> pd.DataFrame:
    a = run.algo
    metrics = {k: np.asarray(v) for k, v in metrics.items()}
    columns = {"p": grid.p, "lr": grid.lr, "seed": grid.seeds}
    head = {"env": run.env.name, "backend": envs.backend(run.env), "algo": a.name, "form": a.form}
    if a.form in EPOCH_FORMS:
        constants = head
        if a.form == "actor_critic":
            constants = {**head, "actor_loss": static.actor_loss, "mirror": static.mirror,
                         "step_size": static.step_size}
        else:
            del columns["p"]
        names = EPOCH_FORMS[a.form].metrics
        frame = tidy_epochs(metrics, columns, constants, static.iterations)
        frame = frame[[*frame.columns.drop(list(names)), *names]]
    else:
        constants = {**head, "estimator": a.estimator, "gradient": a.gradient, "mirror": a.mirror,
                     "step_size": a.step_size}
        frame = tidy(metrics, columns, constants)
    frame.insert(frame.columns.get_loc("seed"), "gamma", run.env.gamma)
    return frame


def summary(run: RunConfig, frame: pd.DataFrame, compile_s: float, run_s: float, path) -> str:
    """One line: the final-window value over the runs, the budget, the timings and the CSV."""
    last = frame[frame.iteration > 0.9 * frame.iteration.max()]
    if run.algo.form in EPOCH_FORMS:
        value, budget = "eval_return_mean", f"{int(frame.env_steps.max()):,} env steps"
    else:
        value = "value_exact" if "value_exact" in frame else "return_mean"
        budget = f"{int(frame.trajectories.max())} trajectories"
    finals = last.groupby([c for c in ("seed", "p", "lr") if c in last], dropna=False)[value].mean()
    ok = finals[np.isfinite(finals)]
    failed = f" ({len(finals) - len(ok)} runs non-finite, left out)" if len(ok) < len(finals) else ""
    return (f"{run.env.name}/{run.algo.name}: {value} over the last 10% = {ok.mean():.3f} "
            f"+- {ok.std(ddof=0):.3f} across {len(ok)} runs{failed}, {budget} each; "
            f"compile {compile_s:.1f}s, run {run_s:.1f}s -> {path}")
