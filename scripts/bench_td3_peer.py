"""Our TD3 against CleanRL's (``td3_continuous_action_jax.py``) on Gymnasium's Hopper-v5, matched settings.

    git clone https://github.com/vwxyzjn/cleanrl /tmp/cleanrl && pip install tyro  # CleanRL's command line
    python scripts/bench_td3_peer.py --cleanrl /tmp/cleanrl --seeds 3 --env-steps 100000 --out results/td3_hopper_v5

Both sides: Hopper-v5 (native MuJoCo, 1000-step time limit as truncation), one env, one update per env
step after ``--start-steps`` uniform random steps, 256-256 ReLU actor (tanh) and twin critics, Adam at
3e-4, minibatch 256, gamma 0.99, tau 0.005, exploration noise 0.1, target noise 0.2 clipped at 0.5, the
actor and targets updated every 2nd critic update, a 1M replay. The measure both log is the return of
every training episode (with exploration noise) against env steps; ours also evaluates 10 deterministic
episodes every 5000 steps, which CleanRL does not.

CleanRL's script runs unchanged (``runpy``), once per seed, with three stand-ins installed first, since
its logging and buffer import PyTorch and it was written for Gymnasium 0.29's vector API:
``torch.utils.tensorboard.SummaryWriter`` records its scalars in memory; ``cleanrl_utils.buffers.ReplayBuffer``
is a NumPy buffer with SB3's uniform sampling (``np.random.randint`` over the filled part, dones =
terminations as its ``handle_timeout_termination=False``); and ``gymnasium.vector.SyncVectorEnv`` resets in
the same step (Gymnasium 1.x's ``AutoresetMode.SAME_STEP``) and hands the final observation and
episode statistics back under 0.29's keys (``final_observation``, ``final_info``). Ours: ``vrmpo-train
env=hopper env.backend=gymnasium algo=td3`` with the overrides printed in the summary, all seeds vmapped.

Writes to --out: ``returns.csv`` (impl, seed, env_steps, return: one row per training episode; ours also
its evaluation rows, impl "ours (eval)"), ``curves.png`` (training returns in windows of 5000 steps, mean
± std over seeds), ``summary.md`` (the table, both commands, the machine), ``ours/metrics.csv``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import runpy
import shlex
import subprocess
import sys
import time
import types
from pathlib import Path

import gymnasium
import jax
import matplotlib
import numpy as np
import pandas as pd
from hydra import compose, initialize_config_dir

from vrmpo import train
from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra

matplotlib.use("Agg")
import matplotlib.pyplot as plt

WINDOW = 5000  # env steps per point of the curves


class _Tensor(np.ndarray):
    """An array with torch's ``.numpy()``, which CleanRL calls on every sampled batch."""

    def numpy(self):
        return np.asarray(self)


class _Samples(types.SimpleNamespace):
    pass


class _ReplayBuffer:
    """SB3's ReplayBuffer as CleanRL builds it (one env, no memory optimisation, dones = terminations)."""

    def __init__(self, size, observation_space, action_space, device="cpu", handle_timeout_termination=True):
        del device, handle_timeout_termination
        self.size, self.pos, self.full = int(size), 0, False
        self.obs = np.zeros((self.size, *observation_space.shape), np.float32)
        self.next_obs = np.zeros_like(self.obs)
        self.actions = np.zeros((self.size, *action_space.shape), np.float32)
        self.rewards, self.dones = np.zeros((self.size, 1), np.float32), np.zeros((self.size, 1), np.float32)

    def add(self, obs, next_obs, action, reward, done, infos):
        del infos
        i = self.pos
        self.obs[i], self.next_obs[i], self.actions[i] = obs[0], next_obs[0], action[0]
        self.rewards[i], self.dones[i] = reward[0], done[0]
        self.pos = (self.pos + 1) % self.size
        self.full = self.full or self.pos == 0

    def sample(self, batch_size):
        idx = np.random.randint(0, self.size if self.full else self.pos, size=batch_size)
        return _Samples(**{k: getattr(self, a)[idx].view(_Tensor) for k, a in (
            ("observations", "obs"), ("next_observations", "next_obs"), ("actions", "actions"),
            ("rewards", "rewards"), ("dones", "dones"))})


class _SameStepVectorEnv(gymnasium.vector.SyncVectorEnv):
    """Gymnasium 1.x's vector env with 0.29's same-step autoreset and info keys."""

    def __init__(self, env_fns, **kwargs):
        super().__init__(env_fns, autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP, **kwargs)

    def step(self, actions):
        obs, reward, terminated, truncated, info = super().step(actions)
        if "final_obs" in info:
            ended = info["_final_info"]
            info["final_observation"] = info.pop("final_obs")
            stats = info["final_info"]["episode"]
            info["final_info"] = [{"episode": {"r": stats["r"][i], "l": stats["l"][i]}} for i in np.flatnonzero(ended)]
        return obs, reward, terminated, truncated, info


def _stand_ins(scalars: list) -> dict:
    class SummaryWriter:
        def __init__(self, *args, **kwargs):
            pass

        def add_scalar(self, tag, value, step):
            scalars.append((tag, float(value), int(step)))

        def add_text(self, *args, **kwargs):
            pass

        def close(self):
            pass

    torch, utils, tb = (types.ModuleType(n) for n in ("torch", "torch.utils", "torch.utils.tensorboard"))
    tb.SummaryWriter, torch.utils, utils.tensorboard = SummaryWriter, utils, tb
    torch.device = type("device", (), {})  # tyro looks it up once torch is imported
    buffers = types.ModuleType("cleanrl_utils.buffers")
    buffers.ReplayBuffer = _ReplayBuffer
    return {"torch": torch, "torch.utils": utils, "torch.utils.tensorboard": tb, "cleanrl_utils.buffers": buffers}


def cleanrl_side(args) -> tuple[pd.DataFrame, float, str]:
    script = args.cleanrl / "cleanrl" / "td3_continuous_action_jax.py"
    if not script.is_file():
        sys.exit(f"bench_td3_peer.py: error: {script} is missing; --cleanrl must be a clone of "
                 f"github.com/vwxyzjn/cleanrl")
    rows, start = [], time.perf_counter()
    flags = ["--env-id", "Hopper-v5", "--total-timesteps", str(args.env_steps), "--learning-starts",
             str(args.start_steps)]
    for seed in range(args.seeds):
        scalars: list = []
        saved = {k: sys.modules.get(k) for k in ("torch", "torch.utils", "torch.utils.tensorboard",
                                                 "cleanrl_utils.buffers")}
        sys.modules.update(_stand_ins(scalars))
        sys.argv = [str(script), "--seed", str(seed), *flags]
        vector = gymnasium.vector.SyncVectorEnv
        gymnasium.vector.SyncVectorEnv = _SameStepVectorEnv
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                runpy.run_path(str(script), run_name="__main__")
        finally:
            gymnasium.vector.SyncVectorEnv = vector
            for k, v in saved.items():
                sys.modules.pop(k, None) if v is None else sys.modules.__setitem__(k, v)
        rows += [{"impl": "cleanrl", "seed": seed, "env_steps": step + 1, "return": value}
                 for tag, value, step in scalars if tag == "charts/episodic_return"]
        print(f"cleanrl seed {seed}: {sum(t == 'charts/episodic_return' for t, _, _ in scalars)} episodes, "
              f"{time.perf_counter() - start:.0f}s so far", flush=True)
    return pd.DataFrame(rows), time.perf_counter() - start, shlex.join(["python", str(script), *flags])


def ours_side(args) -> tuple[pd.DataFrame, float, str]:
    overrides = ["env=hopper", "env.backend=gymnasium", "algo=td3", f"budget.env_steps={args.env_steps}",
                 f"num_seeds={args.seeds}", "algo.hidden=[256,256]", f"algo.start_steps={args.start_steps}",
                 "algo.minibatch=256", "algo.lr=0.0003", "algo.epoch_steps=5000"]
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        run = from_hydra(compose("config", overrides=overrides))
    start = time.perf_counter()
    frame = train.run(run, args.out / "ours")
    seconds = time.perf_counter() - start
    frame = frame[frame.train_episodes > 0]
    train_rows = frame.assign(impl="ours", **{"return": frame.train_return_mean})
    eval_rows = frame.assign(impl="ours (eval)", **{"return": frame.eval_return_mean})
    rows = pd.concat([train_rows, eval_rows])[["impl", "seed", "env_steps", "return"]]
    return rows, seconds, "vrmpo-train " + shlex.join(overrides)


def curves(returns: pd.DataFrame, path: Path) -> pd.DataFrame:
    """Training returns per window of WINDOW env steps (mean over the window's episodes, then over seeds)."""
    returns = returns.assign(window=(returns.env_steps - 1) // WINDOW * WINDOW + WINDOW)
    per_seed = returns.groupby(["impl", "seed", "window"])["return"].mean().reset_index()
    table = per_seed.groupby(["impl", "window"])["return"].agg(["mean", "std", "count"]).reset_index()
    fig, ax = plt.subplots(figsize=(7, 4))
    for impl, part in table.groupby("impl"):
        ax.plot(part.window, part["mean"], label=impl)
        ax.fill_between(part.window, part["mean"] - part["std"].fillna(0), part["mean"] + part["std"].fillna(0),
                        alpha=0.2)
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return")
    ax.set_title("TD3 on Hopper-v5 (mean ± std over seeds)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument("--cleanrl", type=Path, required=True, help="a clone of github.com/vwxyzjn/cleanrl")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--env-steps", type=int, default=100_000)
    parser.add_argument("--start-steps", type=int, default=25_000, help="uniform random steps first (both)")
    parser.add_argument("--out", type=Path, default=Path("results/td3_hopper_v5"))
    args = parser.parse_args()
    command = shlex.join(["python", *sys.argv])  # before CleanRL's runs replace sys.argv
    args.out.mkdir(parents=True, exist_ok=True)
    sys.path.insert(0, str(args.cleanrl))
    ours, ours_s, ours_cmd = ours_side(args)
    peer, peer_s, peer_cmd = cleanrl_side(args)
    returns = pd.concat([ours, peer], ignore_index=True)
    returns.to_csv(args.out / "returns.csv", index=False)
    table = curves(returns, args.out / "curves.png")
    last = table[table.window == table.window.max()].set_index("impl")
    commit, ours_commit = (subprocess.run(["git", "-C", str(d), "rev-parse", "--short", "HEAD"], capture_output=True,
                                          text=True, check=False).stdout.strip()
                           for d in (args.cleanrl, Path(__file__).parent))
    lines = [f"# TD3 on Hopper-v5: ours against CleanRL ({args.seeds} seeds, {args.env_steps:,} env steps each)", "",
             (f"- machine: {platform.machine()}, {os.cpu_count()} CPU cores, jax {jax.__version__} "
             f"({jax.default_backend()}), gymnasium {gymnasium.__version__}"),
             f"- ours{f' {ours_commit}' if ours_commit else ''}: `{ours_cmd}` ({ours_s:.0f} s, seeds vmapped)",
             (f"- CleanRL{f' {commit}' if commit else ''}: `{peer_cmd} --seed S` for S in 0..{args.seeds - 1} "
             f"({peer_s:.0f} s, one after another), through `{command}`"), "",
             (f"Training-episode return in the last window of {WINDOW:,} env steps (ending at "
             f"{int(table.window.max()):,}), mean ± std over seeds of each seed's window mean; ours (eval): the "
             f"deterministic evaluation there:"), "",
             "| impl | return | seeds |", "|---|---|---|"]
    lines += [f"| {impl} | {r['mean']:.1f} ± {0 if np.isnan(r['std']) else r['std']:.1f} | {int(r['count'])} |"
              for impl, r in last.iterrows()]
    lines += ["", "Every window (mean over seeds):", "",
              table.pivot(index="window", columns="impl", values="mean").round(1).to_markdown()]
    (args.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
