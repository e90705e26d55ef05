"""``vrmpo-eval RUN_DIR``: the saved policies of a run (or of every job of a multirun) played again.

The run's config, saved with its policies (``vrmpo.saved_policy``), rebuilds env and
policy; each member of the grid then plays ``--episodes`` episodes in one jitted,
vmapped program, with the policy the run evaluated: the mean (or argmax) action of
the epoch forms (Algorithm 3, TD3/DDPG, PPO/TRPO), a sample of the softmax policy
of the trajectory form (REINFORCE, VPG, MPO, VRMPO). Without ``--seed`` the keys are
those of the run's last evaluation, so with its episode count the returns are the
run's own last ``eval_return_mean``; with ``--seed S`` every member plays the
episodes of ``jax.random.key(S)``. ``--env-backend gymnasium`` plays them in
Gymnasium's own env instead (classic control: CartPole-v1, Acrobot-v1,
MountainCar-v0, Pendulum-v1; MuJoCo: the v5 tasks), seeded S, S + 1, ...

Prints mean ± std per member and writes ``eval.csv`` (one row per member and
episode) to ``--out`` (default: RUN_DIR); ``--video PATH`` (.mp4 or .gif) renders the
best member's best episode (``vrmpo.render``). Bad input ends with one line and
exit status 2, before anything is written.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from vrmpo.config import ConfigError

USER_ERROR = 2
EVAL_FILE = "eval.csv"
TRAJECTORY_EPISODES = 10  # the default --episodes of a trajectory-form run, which has no evaluation of its own


@dataclass
class Job:
    """One run dir's saved policies, rebuilt."""

    dir: Path
    saved: object  # saved_policy.Saved
    run: object  # RunConfig
    env: object
    program: object
    static: object
    learner: object  # leaves [G, ...]
    members: np.ndarray  # indices into the grid: those asked for


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(USER_ERROR)


def _parser() -> _Parser:
    from vrmpo.results import version

    parser = _Parser(prog="vrmpo-eval", description="Evaluate (and render) the saved policies of a vrmpo-train "
                     "run or of every job of a multirun.")
    parser.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="a run dir (with policy.npz) or a multirun dir")
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    parser.add_argument("--episodes", type=int, metavar="N",
                        help="episodes per member (default: the run's algo.eval_episodes; "
                             f"{TRAJECTORY_EPISODES} for trajectory-form runs)")
    parser.add_argument("--member", action="append", default=[], metavar="KEY=VALUE[,KEY=VALUE]",
                        help="only the members with these seed, p and lr, e.g. seed=3,p=1.5 (repeatable; "
                             "default: every member)")
    parser.add_argument("--seed", type=int, help="play the episodes of this key (default: the run's last "
                        "evaluation's keys; seed 0 for runs that have none)")
    parser.add_argument("--env-backend", choices=("run", "gymnasium"), default="run",
                        help="where to play: the run's own env (default), or Gymnasium's env of the same task")
    parser.add_argument("--video", type=Path, metavar="PATH", help="render the best member's best episode to "
                        "PATH (.mp4 or .gif)")
    parser.add_argument("--out", type=Path, metavar="DIR", help=f"where {EVAL_FILE} goes (default: RUN_DIR)")
    return parser


def _members(filters: list[str], saved) -> np.ndarray:
    """Indices of the grid members matching any of ``filters`` ('seed=3,p=1.5'); all if none."""
    if not filters:
        return np.arange(len(saved))
    columns = {"seed": saved.seed, "p": saved.p, "lr": saved.lr}
    chosen = np.zeros(len(saved), bool)
    for text in filters:
        match = np.ones(len(saved), bool)
        for part in text.split(","):
            key, _, value = part.partition("=")
            if key.strip() not in columns:
                raise ConfigError(f"--member {text}: {key.strip()!r} is not seed, p or lr")
            try:
                number = float(value)
            except ValueError:
                raise ConfigError(f"--member {text}: {value!r} is not a number") from None
            column = columns[key.strip()]
            match &= np.isclose(column.astype(np.float64), np.float32(number) if key.strip() != "seed" else number)
        chosen |= match
    return np.flatnonzero(chosen)


def grid_text(saved) -> str:
    """E.g. 'seed 0, 1, 2; lr 0.001': the values of each key of the grid (p and lr where set)."""
    parts = []
    for name, column in (("seed", saved.seed), ("p", saved.p), ("lr", saved.lr)):
        values = sorted({float(v) for v in column.tolist() if not np.isnan(v)})
        if values:
            parts.append(f"{name} " + ", ".join(f"{v:g}" for v in values[:8]) + (", ..." if len(values) > 8 else ""))
    return "; ".join(parts)


def _job(directory: Path, filters: list[str]) -> Job:
    import jax
    from omegaconf import OmegaConf

    from vrmpo import saved_policy, train
    from vrmpo.algos import loop
    from vrmpo.config import from_hydra

    saved = saved_policy.load(directory / saved_policy.POLICY_FILE)
    run = from_hydra(OmegaConf.create(saved.meta["config"]))
    grid = train.make_grid(run)
    if not (np.array_equal(grid.seeds, saved.seed) and np.array_equal(grid.p, saved.p, equal_nan=True)
            and np.array_equal(grid.lr, saved.lr, equal_nan=True)):
        raise saved_policy.PolicyError(f"{directory / saved_policy.POLICY_FILE}: its members are not the grid "
                                       f"of its own config")
    members = _members(filters, saved)
    env = train.make_env(run)
    program, static = train.build(run, env)
    template = loop.learner(jax.eval_shape(program.init, grid.keys(), grid.hparams()).carry)
    learner = saved_policy.restore(saved, template, directory / saved_policy.POLICY_FILE)
    return Job(directory, saved, run, env, program, static, learner, members)


def _policy_dirs(root: Path) -> list[Path]:
    from vrmpo.saved_policy import POLICY_FILE, PolicyError

    if not root.is_dir():
        raise ConfigError(f"{root} is not a directory")
    if (root / POLICY_FILE).is_file():
        return [root]
    found = sorted(p.parent for p in root.rglob(POLICY_FILE) if ".checkpoints" not in p.parts)
    if not found:
        raise PolicyError(f"{root} has no saved policy ({POLICY_FILE}), nor any run dir under it that has one")
    return found


def _gymnasium_env(job: Job):
    """The env of ``--env-backend gymnasium``: ('classic', gymnasium id) or ('mujoco', host env)."""
    from vrmpo import envs
    from vrmpo.render import CLASSIC_IDS

    name = job.run.env.name
    if name in CLASSIC_IDS:
        return "classic", CLASSIC_IDS[name]
    if name in envs.MUJOCO:
        env = envs.make(name, backend="gymnasium", horizon=job.run.env.horizon)
        if (env.obs_size, env.action_size) != (job.env.obs_size, job.env.action_size):
            raise ConfigError(f"--env-backend gymnasium: {env.env_id} has {env.obs_size} observations and "
                              f"{env.action_size} actions, the policy of {job.dir} (env.backend="
                              f"{job.run.env.backend}) {job.env.obs_size} and {job.env.action_size}")
        return "mujoco", env
    raise ConfigError(f"--env-backend gymnasium: env={name} has no Gymnasium twin; choose from "
                      f"{', '.join([*CLASSIC_IDS, *envs.MUJOCO])}")


def _keys(job: Job, seed: int | None):
    """[M] typed keys of the asked members' episodes."""
    import jax

    if seed is None and job.saved.eval_key is not None:
        return jax.random.wrap_key_data(job.saved.eval_key[job.members])
    return jax.vmap(lambda _: jax.random.key(0 if seed is None else seed))(np.arange(len(job.members)))


def _take(tree, index):
    import jax

    return jax.tree.map(lambda x: x[index], tree)


def _play(job: Job, episodes: int, seed: int | None, env):
    """(returns [M, n], lengths [M, n]) of the asked members in ``env`` (the run's, or its host twin)."""
    import jax

    from vrmpo import episodes as episodes_lib

    horizon = job.static.horizon

    def one(learner, key):
        return episodes_lib.evaluate(env, lambda obs, k: job.program.act(learner, obs, k), key, episodes, horizon)

    returns, lengths = jax.jit(jax.vmap(one))(_take(job.learner, job.members), _keys(job, seed))
    return np.asarray(returns), np.asarray(lengths)


def _act_one(job: Job):
    """The evaluated policy on one host observation, jitted: (learner, obs [...], key) -> action."""
    import jax

    return jax.jit(lambda learner, obs, key: job.program.act(learner, obs[None], key)[0])


def _play_classic(job: Job, gym_id: str, episodes: int, seed: int | None):
    """(returns [M, n], lengths [M, n]) in ``gymnasium.make(gym_id)``, episode i reset with seed S + i."""
    import gymnasium
    import jax

    seed = 0 if seed is None else seed
    act = _act_one(job)
    env = gymnasium.make(gym_id, max_episode_steps=job.run.env.horizon)
    returns, lengths = np.zeros((len(job.members), episodes)), np.zeros((len(job.members), episodes))
    for m, g in enumerate(job.members):
        learner = _take(job.learner, g)
        for i in range(episodes):
            obs, _ = env.reset(seed=seed + i)
            key, done = jax.random.fold_in(jax.random.key(seed), i), False
            while not done:
                key, step_key = jax.random.split(key)
                action = np.asarray(act(learner, np.asarray(obs, np.float32), step_key))
                obs, reward, terminated, truncated, _ = env.step(action.item() if action.ndim == 0 else action)
                returns[m, i] += reward
                lengths[m, i] += 1
                done = terminated or truncated
    env.close()
    return returns, lengths


def _frames(job: Job, member: int, episode: int, episodes: int, seed: int | None):
    """(frames, fps) of episode ``episode`` of grid member ``member``, played as ``_play`` plays it."""
    import jax

    from vrmpo import envs, render
    from vrmpo import episodes as episodes_lib

    name, horizon = job.run.env.name, job.static.horizon
    learner = _take(job.learner, member)
    key = _keys(job, seed)[int(np.flatnonzero(job.members == member)[0])]
    act = lambda obs, k: job.program.act(learner, obs, k)
    if getattr(job.env, "on_host", False):  # replayed in a gymnasium env of its own, from the same reset seed
        return _host_frames(job, learner, key, episode, episodes)
    if name in envs.MUJOCO:
        view, fps = job.env.qpos, 1.0 / job.env.dt
    else:
        view = lambda state: state
        fps = float(_gym_fps(render.CLASSIC_IDS[name]))
    views, alive, _ = jax.jit(lambda k: episodes_lib.record(job.env, act, k, episodes, horizon, view))(key)
    length = int(np.asarray(alive)[:, episode].sum())  # the reset state, then one per live step
    views = jax.tree.map(lambda x: np.asarray(x)[: length + 1, episode], views)
    step, rate = render.stride(fps)
    views = jax.tree.map(lambda x: x[::step], views)
    if name in envs.MUJOCO:
        return render.mujoco_frames(job.env.mj_model, views), rate
    return render.classic_frames(name, views), rate


def _gym_fps(gym_id: str) -> int:
    """The steps per second of simulated time that gymnasium renders ``gym_id`` at."""
    import gymnasium

    env = gymnasium.make(gym_id)
    fps = env.metadata["render_fps"]
    env.close()
    return fps


def _host_frames(job: Job, learner, key, episode: int, episodes: int):
    import jax

    from vrmpo import render
    from vrmpo.envs.gymnasium_mujoco import make, reset_seed

    env = make(job.env.env_id, job.static.horizon)
    reset_key = jax.random.key_data(jax.random.split(key, episodes)[episode])
    obs, _ = env.reset(seed=reset_seed(np.asarray(reset_key)))
    act = _act_one(job)
    qpos, done, t = [env.unwrapped.data.qpos.copy()], False, 0
    while not done:
        action = np.asarray(act(learner, np.asarray(obs, np.float32), jax.random.fold_in(key, t)), np.float64)
        obs, _, terminated, truncated, _ = env.step(action)
        qpos.append(env.unwrapped.data.qpos.copy())
        done, t = terminated or truncated, t + 1
    step, rate = render.stride(1.0 / env.unwrapped.dt)
    frames = render.mujoco_frames(env.unwrapped.model, np.stack(qpos)[::step])
    env.close()
    return frames, rate


def main(argv: list[str] | None = None) -> None:
    args = _parser().parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless rendering
    try:
        _main(args)
    except ConfigError as error:
        print(f"vrmpo-eval: error: {error}", file=sys.stderr)
        sys.exit(USER_ERROR)
    except KeyboardInterrupt:
        print("vrmpo-eval: interrupted; nothing was written", file=sys.stderr)
        sys.exit(130)


def _main(args) -> None:
    import pandas as pd

    from vrmpo import render
    from vrmpo.results import write_csv

    if args.episodes is not None and args.episodes < 1:
        raise ConfigError(f"--episodes {args.episodes}: play at least one episode")
    out = args.run_dir if args.out is None else args.out
    jobs = [_job(d, args.member) for d in _policy_dirs(args.run_dir)]  # every check before any episode
    if not any(len(job.members) for job in jobs):
        grids = "; ".join(f"{job.dir}: {grid_text(job.saved)}" for job in jobs[:4])
        raise ConfigError(f"--member {' '.join(args.member)}: no such member in {args.run_dir} ({grids}"
                          f"{'; ...' if len(jobs) > 4 else ''})")
    jobs = [job for job in jobs if len(job.members)]
    if args.video is not None:
        for job in jobs:
            render.check(args.video, job.run.env.name)
    rows, best = [], None
    for job in jobs:
        trajectory = job.run.algo.form == "trajectory"
        n = args.episodes or (TRAJECTORY_EPISODES if trajectory else job.static.eval_episodes)
        backend = job.saved.meta["backend"]
        if args.env_backend == "gymnasium":
            kind, target = _gymnasium_env(job)
            backend = "gymnasium"
            returns, lengths = (_play_classic(job, target, n, args.seed) if kind == "classic"
                                else _play(job, n, 0 if args.seed is None else args.seed, target))
        else:
            returns, lengths = _play(job, n, args.seed, job.env)
        name = os.path.relpath(job.dir, args.run_dir)
        own_keys = args.env_backend == "run" and args.seed is None and job.saved.eval_key is not None
        print(f"{job.dir}: {job.run.env.name}/{job.run.algo.name} on {backend}, {n} episodes per member"
              f"{' (the keys of the run' + chr(39) + 's last evaluation)' if own_keys else ''}")
        for m, g in enumerate(job.members):
            status = "diverged" if job.saved.diverged[g] else "ok"
            member = {"seed": int(job.saved.seed[g]), "p": float(job.saved.p[g]), "lr": float(job.saved.lr[g])}
            label = ", ".join(f"{k}={v:g}" for k, v in member.items() if not np.isnan(v))
            flag = f" (diverged in epoch {job.saved.diverged[g]}: its last finite policy)" if status != "ok" else ""
            print(f"  {label}: return {returns[m].mean():.2f} ± {returns[m].std():.2f}, length "
                  f"{lengths[m].mean():.1f}{flag}")
            for i in range(n):
                rows.append({"run": name, "env": job.run.env.name, "backend": backend, "algo": job.run.algo.name,
                             **member, "status": status, "episode": i, "return": returns[m, i],
                             "length": int(lengths[m, i])})
            score = returns[m].mean()
            if status == "ok" and (best is None or score > best[0]):
                best = (score, job, int(g), int(np.argmax(returns[m])), n)
    path = write_csv(pd.DataFrame(rows), out / EVAL_FILE)
    print(f"wrote {path}")
    if args.video is not None:
        if best is None:
            raise ConfigError("--video: every member diverged; there is no policy to show")
        _, job, member, episode, n = best
        if args.env_backend == "gymnasium" and not getattr(job.env, "on_host", False):
            print("  (the video is of the run's own env)")
        frames, fps = _frames(job, member, episode, n, args.seed)
        render.write(args.video, frames, fps)
        print(f"wrote {args.video}: {len(frames)} frames at {fps:.0f} fps, seed {job.saved.seed[member]}, "
              f"episode {episode}")


if __name__ == "__main__":
    main()
