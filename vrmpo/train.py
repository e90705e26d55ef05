"""``build(run)`` and ``run(run, out_dir)``: the seeds x p x lr grid in one compiled, vmapped program,
for every form (``vrmpo.config.FORMS``): the trajectory methods (Algorithms 1/2, REINFORCE, VPG), Algorithm 3,
and the baselines TD3/DDPG and PPO/TRPO."""

from __future__ import annotations

import contextlib
import itertools
import json
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from tqdm import tqdm

from vrmpo import envs, policies, saved_policy, shard
from vrmpo.algos import loop, pg
from vrmpo.algos.forms import EPOCH_FORMS
from vrmpo.checkpoint import Checkpoints
from vrmpo.config import ConfigError, RunConfig
from vrmpo.results import (
    INCOMPLETE_FILE,
    METRICS_FILE,
    RESUME,
    RUN_FILE,
    Interrupted,
    Stopped,
    find_complete,
    tidy,
    tidy_epochs,
    write_csv,
    write_record,
)
from vrmpo.saved_policy import POLICY_FILE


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


def make_env(run: RunConfig):
    """The run's env, as its config names it."""
    try:
        return envs.make(run.env.name, **run.env.options)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def build(run: RunConfig, env=None) -> tuple[loop.Program, object]:
    """Returns (program, static): see ``vrmpo.algos.loop.Program``, ``pg.make_train`` and ``off_policy.make_train``.
    ``env``: the run's (``make_env``), made here if not given."""
    env = make_env(run) if env is None else env
    static = run.static()
    if run.algo.form in EPOCH_FORMS:
        return EPOCH_FORMS[run.algo.form].make_train(static, env), static
    try:
        policy = policies.make(run.env.policy, env, **run.env.policy_options)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"env.policy: {e}") from None
    exact = getattr(env, "exact_objective", None) if run.env.policy == "linear_softmax" else None
    return pg.make_train(static, env, policy, exact), static


def chunking(epochs: int, chunks: int) -> tuple[int, int]:
    """(epochs per chunk, number of chunks) for at most ``chunks`` chunks; the last may be partial."""
    length = -(-epochs // min(chunks, epochs))
    return length, -(-epochs // length)


def run(run: RunConfig, out_dir: str | Path, echo=None, root: str | Path | None = None) -> pd.DataFrame:
    """Trains the whole grid, one compiled chunk of epochs after another, and writes ``out_dir/metrics.csv``.

    Every ``run.checkpoint_every`` chunks the whole state is saved under
    ``root/.checkpoints`` (``root`` is ``out_dir`` unless given, e.g. a
    multirun's sweep dir). With ``run.resume``, a complete result of the same
    config anywhere under ``root`` is returned without training, and otherwise
    the run goes on from its checkpoint; either way the CSV is that of an
    uninterrupted run. ``echo`` gets the "compiling" line, one progress line per
    chunk and the summary; on a terminal, a bar on stderr shows the chunks with rate and ETA besides
    (``echo`` should print through ``tqdm.write`` then, as the default does, to keep it whole).
    """
    echo = echo or _say
    out_dir = Path(out_dir)
    root = out_dir if root is None else Path(root)
    name = f"{run.env.name}/{run.algo.name}"
    if run.resume and (done := find_complete(root, run.key)) is not None:
        echo(f"{name}: skipped, the complete results of this config are in {done} (resume=true)")
        return pd.read_csv(done / METRICS_FILE)
    host = run.env.backend in envs.HOST_BACKENDS  # MuJoCo state on the host: no checkpoint can hold it
    if host and run.resume:
        raise ConfigError(f"resume=true: env.backend={run.env.backend} keeps its envs' MuJoCo state in this "
                          f"process, which no checkpoint holds, and no complete result of this config is under "
                          f"{root}; run without resume=true to train from the start")
    grid = make_grid(run)
    split = shard.split(len(grid), run.devices)
    start = time.perf_counter()
    built = _built(run, grid, split)
    program, static, length, num_chunks = built.program, built.static, built.length, built.num_chunks
    by_epoch = run.algo.form in EPOCH_FORMS
    runs = (f"{len(grid)} runs ({run.num_seeds} seeds x {len(run.sweep_p)} p x {len(run.sweep_lr)} lr) "
            f"{split.describe()}")
    if by_epoch:
        echo(f"compiling {name} ({run.algo.form} form; backend {envs.backend(run.env)}): "
             f"{runs}, {static.epochs} epochs of {static.steps_per_epoch} env steps "
             f"({static.iterations} iterations of {static.steps_per_iteration}) each, in {num_chunks} chunks")
    else:
        per_epoch = static.big_batch + static.inner_steps * static.batch
        rounded = (f" (budget.trajectories={run.trajectories} rounded down to {static.epochs * per_epoch}: whole "
                   f"epochs of {per_epoch})" if static.epochs * per_epoch != run.trajectories else "")
        echo(f"compiling {name}: {runs}, {static.epochs * static.steps_per_epoch} iterations each{rounded}, "
             f"in {num_chunks} chunks")
    keys, hp = grid.keys(), grid.hparams()
    store = Checkpoints(root, run.key)
    restored = store.restore(built.template) if run.resume else None
    keys, hp = split.pad(keys), split.pad(hp)
    if restored is None:
        store.clear()  # a stale checkpoint of this config must not mix with a fresh run
        done, state, pieces = 0, built.init(keys, hp), []
    else:
        done, state, saved = restored
        state, pieces = split.pad_state(state), [saved]
        echo(f"  resuming from {store.path} after chunk {done}/{num_chunks}")
    if built.chunk is None:
        built.chunk = split.chunk(program, length).lower(state, hp).compile()
    compiled = built.chunk
    compile_s = time.perf_counter() - start
    echo(f"  compiled in {compile_s:.1f}s")
    latest = "eval_return_mean" if by_epoch else "return_mean"
    # chunks run by this call (fewer than num_chunks - done if every run diverges), the last saved, the current
    ran, saved_at, at = 0, done, done + 1
    bar = tqdm(total=num_chunks, initial=done, desc=name, unit="chunk", leave=False, disable=None)  # None: tty only
    try:
        for c in range(done, num_chunks):
            at = c + 1
            state, metrics = compiled(state, hp)
            ran += 1
            pieces.append(split.take(jax.device_get(metrics)))
            epochs = min((c + 1) * length, program.epochs)
            diverged = split.take(np.asarray(state.diverged)) > 0
            elapsed = time.perf_counter() - start - compile_s
            eta = elapsed / (c + 1 - done) * (num_chunks - c - 1)  # from this call's chunks so far
            echo(_progress(static, by_epoch, epochs, split.take(np.asarray(state.env_steps, np.int64)), diverged,
                           pieces[-1][latest][:, epochs - c * length - 1], elapsed, eta))
            bar.update()
            if diverged.all():
                echo(f"  every run has diverged; stopping after chunk {c + 1}/{num_chunks}")
                break
            if run.checkpoint_every and not host and (c + 1) % run.checkpoint_every == 0 and c + 1 < num_chunks:
                pieces = [_concat(pieces)]
                store.save(c + 1, split.take(state), pieces[0])
                saved_at = c + 1
    except BaseException as error:  # a kill (Ctrl-C) or a failure: keep what was trained, say where it is
        kept = _keep_incomplete(run, built, grid, pieces, state, split, out_dir)
        where = (f"the last checkpoint (after chunk {saved_at}/{num_chunks}) is in {store.path}" if saved_at else
                 "no checkpoint was saved yet")
        again = ("run the same command to start again (env.backend=gymnasium keeps no checkpoints)" if host
                 else RESUME)
        rows = f"the rows of {kept[1]}/{program.epochs} epochs are in {kept[0]}" if kept else "no epoch finished"
        with contextlib.suppress(Exception):  # e.g. the broken pipe that stopped the run: report it below
            echo(f"  {name} stopped in chunk {at}/{num_chunks}: {rows}; {where}; {again}")
        if isinstance(error, Exception):
            message = (str(error).strip().splitlines() or [""])[0]
            raise Stopped(f"{name}: {type(error).__name__}{': ' + message if message else ''}, in chunk "
                          f"{at}/{num_chunks}; {rows}; {where}; {again}") from error
        if isinstance(error, KeyboardInterrupt):
            raise Interrupted(again) from error
        raise
    finally:
        bar.close()
    run_s = time.perf_counter() - start - compile_s
    metrics = _metrics(pieces, program.epochs, len(grid))
    frame = to_frame(run, static, grid, metrics, split.take(np.asarray(state.diverged)))
    (out_dir / RUN_FILE).unlink(missing_ok=True)  # the record of what was here: until the new one, incomplete
    path = write_csv(frame, out_dir / METRICS_FILE)
    (out_dir / INCOMPLETE_FILE).unlink(missing_ok=True)
    saving = time.perf_counter()
    policy = save_policy(out_dir / POLICY_FILE, run, built, grid, split.take(state))
    timing = {"devices": split.devices, "platform": split.platform, "padded_runs": split.padded,
              "compile_s": round(compile_s, 3), "run_s": round(run_s, 3), "chunks_run": ran,
              "policy_write_s": round(time.perf_counter() - saving, 3), "policy_bytes": policy.stat().st_size}
    config = asdict(run) | {"composed": json.loads(run.composed)}
    write_record(out_dir, run.key, config, diverged_runs(frame), timing, policy=POLICY_FILE)
    store.clear()
    echo(summary(run, frame, compile_s, run_s, path))
    return frame


def policy_meta(run: RunConfig, static, env) -> dict:
    """What a saved policy records besides its arrays (``vrmpo.saved_policy``)."""
    sizes = ({"action_size": env.action_size, "action_high": env.action_high} if hasattr(env, "action_size")
             else {"num_actions": env.num_actions})
    hidden = getattr(static, "hidden", None) or run.env.policy_options.get("hidden")
    return {"env": run.env.name, "backend": envs.backend(run.env), "algo": run.algo.name, "form": run.algo.form,
            "policy": run.env.policy if run.algo.form == "trajectory" else None,
            "obs_size": int(getattr(env, "obs_size", 0)) or None, **sizes,
            "hidden": list(hidden) if hidden is not None else None, "key": run.key,
            "config": json.loads(run.composed)}


def save_policy(path: Path, run: RunConfig, built: _Built, grid: Grid, state: loop.State) -> Path:
    """Writes the final learner of every member of ``state`` (unpadded) to ``path`` (``vrmpo.saved_policy``)."""
    state = jax.device_get(state)
    eval_key = None
    if run.algo.form in EPOCH_FORMS:  # the last epoch's evaluation key, to repeat that evaluation exactly
        last = jax.vmap(lambda k: loop.split_epoch_key(k[-1])[1])(state.epoch_keys)
        eval_key = np.asarray(jax.random.key_data(last))
    return saved_policy.save(path, policy_meta(run, built.static, built.env), grid.seeds, grid.p, grid.lr,
                             np.asarray(state.diverged), eval_key, loop.learner(state.carry))


@dataclass
class _Built:
    """A config's traced program: ``init`` jitted, ``chunk`` compiled on first use, ``template`` the
    abstract unpadded ``State`` (what a checkpoint must match)."""

    program: loop.Program
    static: object
    env: object
    length: int  # epochs per chunk
    num_chunks: int
    init: object
    template: loop.State
    chunk: object = None


_LAST: dict[str, _Built] = {}  # the last config's, so that a run resumed (or rerun with other seeds) in the same
# process reuses it: tracing an MJX program takes a minute on the CPU


def _built(run: RunConfig, grid: Grid, split: shard.Split) -> _Built:
    """The program of ``run``, traced once per process for every run that differs from it only in its seeds,
    ``resume`` or ``checkpoint.every`` (which enter as arguments or not at all)."""
    token = repr((replace(run, seed=0, resume=False, checkpoint_every=0, key="", composed=""), split.devices))
    if token in _LAST:
        return _LAST[token]
    env = make_env(run)
    program, static = build(run, env)
    length, num_chunks = chunking(program.epochs, run.chunks)
    template = jax.eval_shape(program.init, grid.keys(), grid.hparams())
    _LAST.clear()
    _LAST[token] = _Built(program, static, env, length, num_chunks, split.init(program), template)
    return _LAST[token]


def _keep_incomplete(run, built: _Built, grid, pieces, state, split, out_dir: Path) -> tuple[Path, int] | None:
    """Writes the epochs trained so far to ``out_dir/metrics.incomplete.csv``: (its path, epochs), or None if
    none finished."""
    if not pieces:
        return None
    metrics = _metrics(pieces, built.program.epochs, len(grid))
    frame = to_frame(run, built.static, grid, metrics, split.take(np.asarray(jax.device_get(state.diverged))))
    epochs = min(sum(next(iter(p.values())).shape[1] for p in pieces), built.program.epochs)
    return write_csv(frame, out_dir / INCOMPLETE_FILE), epochs


def _metrics(pieces: list[dict[str, np.ndarray]], epochs: int, members: int) -> dict[str, np.ndarray]:
    """The chunks' metrics, the padding past the K-th epoch cut: each [G, rows per run]."""
    return {k: v[:, :epochs].reshape(members, -1) for k, v in _concat(pieces).items()}


def _concat(pieces: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Chunks' metrics, each [G, epochs, ...], joined along the epochs."""
    return {k: np.concatenate([p[k] for p in pieces], axis=1) for k in pieces[0]}


def _say(line: str) -> None:
    tqdm.write(line)  # above the progress bar, when there is one
    sys.stdout.flush()


def _progress(static, by_epoch: bool, epochs: int, steps: np.ndarray, diverged: np.ndarray, latest: np.ndarray,
              elapsed: float, eta: float) -> str:
    """One progress line after ``epochs`` epochs: env steps, the latest return over the live runs, the time
    so far and the estimated time left."""
    live = latest[~diverged].reshape(int((~diverged).sum()), -1)[:, -1] if not diverged.all() else latest[:0]
    value = np.nanmean(live) if np.isfinite(live).any() else float("nan")
    off = f", {int(diverged.sum())} runs diverged" if diverged.any() else ""
    if by_epoch:
        return (f"  epoch {epochs}/{static.epochs}, env steps {steps.mean():,.0f} per run "
                f"({steps.sum() / max(elapsed, 1e-9):,.0f}/s in all), eval return {value:.2f} "
                f"(mean over runs){off}, {elapsed:.1f}s, ETA {_duration(eta)}")
    iterations = static.epochs * static.steps_per_epoch
    done = epochs * static.steps_per_epoch
    return (f"  iteration {done}/{iterations} ({100 * done / iterations:.0f}%), "
            f"env steps {steps.sum():,} ({steps.mean():,.0f} per run), "
            f"latest return {value:.2f} (mean over runs){off}, {elapsed:.1f}s, ETA {_duration(eta)}")


def _duration(seconds: float) -> str:
    """E.g. '42s', '3m05s', '2h10m'."""
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


def to_frame(run: RunConfig, static, grid: Grid, metrics, diverged: np.ndarray | None = None) -> pd.DataFrame:
    """The tidy frame of the grid's metrics (each [G, rows per run]). ``diverged`` [G] (``State.diverged``)
    ends each diverged run's rows at the epoch that went non-finite; ``status`` says ok or diverged."""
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
    diverged = np.zeros(len(grid), np.int64) if diverged is None else np.asarray(diverged, np.int64)
    per_run = len(frame) // len(grid)
    epoch = np.arange(per_run) // (1 if a.form in EPOCH_FORMS else static.steps_per_epoch) + 1  # 1-based
    member = np.repeat(np.arange(len(grid)), per_run)
    keep = (diverged[member] == 0) | (np.tile(epoch, len(grid)) <= diverged[member])
    frame.insert(frame.columns.get_loc("seed") + 1, "status", np.where(diverged[member] > 0, "diverged", "ok"))
    return frame[keep].reset_index(drop=True)


def diverged_runs(frame: pd.DataFrame) -> list[dict]:
    """The diverged runs of a frame: seed, p and lr (where the frame has them) and the last iteration kept."""
    gone = frame[frame.status == "diverged"]
    keys = [c for c in ("seed", "p", "lr") if c in frame]
    last = gone.groupby(keys, dropna=False).iteration.max().reset_index()
    return [{k: (int(v) if k in ("seed", "iteration") else float(v)) for k, v in row.items()}
            for row in last.to_dict("records")]


def summary(run: RunConfig, frame: pd.DataFrame, compile_s: float, run_s: float, path) -> str:
    """One line: the final-window value over the runs, the budget, the timings and the CSV."""
    last = frame[frame.iteration > 0.9 * frame.iteration.max()]
    if run.algo.form in EPOCH_FORMS:
        value, budget = "eval_return_mean", f"{int(frame.env_steps.max()):,} env steps"
    else:
        value = "value_exact" if "value_exact" in frame else "return_mean"
        budget = f"{int(frame.trajectories.max())} trajectories"
    last = last[last.status == "ok"]
    finals = last.groupby([c for c in ("seed", "p", "lr") if c in last], dropna=False)[value].mean()
    ok = finals[np.isfinite(finals)]
    failed = f" ({len(finals) - len(ok)} runs non-finite, left out)" if len(ok) < len(finals) else ""
    gone = diverged_runs(frame)
    if gone:
        named = "; ".join(", ".join(f"{k} {v:g}" for k, v in r.items()) for r in gone[:8])
        failed += f"; {len(gone)} diverged and stopped ({named}{'; ...' if len(gone) > 8 else ''})"
    return (f"{run.env.name}/{run.algo.name}: {value} over the last 10% = {ok.mean():.3f} "
            f"+- {ok.std(ddof=0):.3f} (std over runs) across {len(ok)} runs{failed}, {budget} each; "
            f"compile {compile_s:.1f}s, run {run_s:.1f}s -> {path}")
