"""Benchmark: brax's own PPO against ours (``algo=ppo``) on MJX inverted_pendulum, one command, same budget.

Both sides get the same env (brax's ``inverted_pendulum``, backend ``mjx``, 1000-step episodes, action
repeat 1), the same number of envs E, unroll of T steps per env per update, M minibatches (one update
consumes one T-step unroll of every env: brax's ``batch_size * num_minibatches == num_envs``), update
epochs, learning rate (Adam), entropy coefficient, discount, GAE lambda, clip, observation normalisation,
the same (400, 300) ReLU policy and value networks, gradient-norm clip (none by default), and the same
env-step budget and evaluation points:
K evaluations of ``--eval-episodes`` deterministic episodes, one after every U updates, where U is picked
so that K * U * E * T is as close to ``--env-steps`` as possible (that product is the budget both get).
Seeds 0..S-1: ours vmaps all seeds in one compiled program; brax's trainer is not vmapped over seeds, so
it runs once per seed, one after another, in the same process.

Writes to ``--out``: ``returns.csv`` (impl, seed, env_steps, eval_return; brax's extra evaluation before
training is the env_steps=0 row), ``summary.md`` (table, machine, command line), ``summary.json``, and
``ours/metrics.csv`` (vrmpo-train's own frame).

    python scripts/bench_ppo_peer.py                                  # both, 3 seeds, 200k steps each
    python scripts/bench_ppo_peer.py --only brax --seeds 1 --env-steps 20000 --out /tmp/ppo_peer

Timings (``time.perf_counter``; every number is for the whole set of seeds):
  env-steps/s - env steps of all seeds / seconds of running, compiled, evaluations included. Ours: the
                "run" seconds train.run reports (compile excluded). brax: from its progress callbacks
                after the first training epoch (which compiles) to the last, so evaluations count too.
  brax sps    - brax's own ``training/sps`` measure over the same epochs: its ``training/walltime``,
                training only, evaluations excluded.
  compile s   - ours: train.run's compile seconds. brax: wall minus budget / env-steps/s, i.e. setup,
                the compile of training epoch and evaluator, and the extra evaluation at step 0.
  wall s      - everything from composing the config / calling ``ppo.train`` to the result.

What cannot be matched (see the module docstring of vrmpo/algos/ppo.py for ours):
  - policy: brax's is a tanh-squashed Gaussian (``tanh_normal``) whose std is learned and state dependent:
    the policy MLP outputs mean and std (softplus + 0.001) together; its entropy term is a sampled
    estimate through the tanh; deterministic evaluation takes tanh(mean). Ours is a Gaussian with a
    linear mean and a state-independent learned log std (initial 0), clipped to [-1, 1] only in the env,
    with the exact entropy; evaluation takes the clipped mean.
  - truncation at 1000 steps: brax masks the truncated transition out of GAE and the losses (no
    bootstrap; its ``bootstrap_on_timeout`` needs a ``time_out`` field its training wrapper lacks);
    ours bootstraps truncated episodes (conf/env/inverted_pendulum.yaml).
  - value net: brax fits it jointly with the policy (one loss, value coefficient 0.5, one Adam, one
    gradient clip over both); ours fits it apart, here with the policy's lr, epochs and minibatches
    (algo.value_lr, algo.value_epochs, algo.value_minibatches) so each update makes the same passes.
  - Adam eps: brax 1e-8 (optax's default), ours 1e-5 (baselines'); neither is a setting.
  - brax extras at their defaults: advantage normalisation per minibatch, reward scaling 1, no value
    clipping, lecun_uniform init, welford observation normaliser (no clip) updated from each unroll
    before its update epochs, minibatches reshuffled every update epoch.
  - brax evaluates num_eval_envs = ``--eval-episodes`` envs for a full 1000 steps with a fixed key chain;
    ours evaluates with its own key per seed and epoch.
  - brax runs seeds in sequence, ours in one vmapped program: on a 2-core CPU the vmapped seeds share the
    cores, so per-seed throughput is not the measure; both tables count env steps of all seeds.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import json
import os
import re
import shlex
import sys
import time
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from vrmpo.results import cpu_name, write_text

ENV = "inverted_pendulum"
EPISODE_LENGTH = 1000


def _device_put_replicated(x, devices):
    """jax<0.10's ``device_put_replicated``: ``x`` stacked once per device, the stack split over them.

    Sharded the way brax's ``pmap`` (axis ``i``) returns its outputs, also on one device: a plain
    ``device_put`` to one device works too, but then the second training epoch compiles again (~40 s).
    """
    devices = list(devices)
    stacked = jax.tree.map(lambda a: jnp.stack([jnp.asarray(a)] * len(devices)), x)
    mesh = jax.sharding.Mesh(np.array(devices), ("i",))
    return jax.device_put(stacked, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("i")))


if not hasattr(jax, "device_put_replicated"):  # removed in jax 0.10; brax 0.14.2's trainers call it
    jax.device_put_replicated = _device_put_replicated


def schedule(args) -> tuple[int, int, int]:
    """(evaluations K, updates per evaluation U, budget K * U * E * T)."""
    per_update = args.num_envs * args.rollout_steps
    updates = max(1, round(args.env_steps / (args.evals * per_update)))
    return args.evals, updates, args.evals * updates * per_update


def run_brax(args, seed: int, evals: int, budget: int, env) -> tuple[list[dict], dict]:
    """One seed of brax's PPO: (rows of returns.csv, timings)."""
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    network_factory = functools.partial(
        ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=tuple(args.hidden),
        value_hidden_layer_sizes=tuple(args.hidden), activation=jax.nn.relu)
    calls = []  # (seconds since the start, env steps, metrics)

    def progress(steps, metrics):
        calls.append((time.perf_counter() - start, int(steps), {k: float(v) for k, v in metrics.items()}))
        print(f"  brax seed {seed}: {int(steps):,}/{budget:,} env steps, eval return "
              f"{calls[-1][2]['eval/episode_reward']:.1f}, {calls[-1][0]:.1f}s", flush=True)

    start = time.perf_counter()
    ppo.train(
        environment=env, num_timesteps=budget, num_envs=args.num_envs, episode_length=EPISODE_LENGTH,
        action_repeat=1, learning_rate=args.lr, entropy_cost=args.entropy, discounting=args.gamma,
        unroll_length=args.rollout_steps, batch_size=args.num_envs // args.minibatches,
        num_minibatches=args.minibatches, num_updates_per_batch=args.epochs, normalize_observations=True,
        clipping_epsilon=args.clip, max_grad_norm=args.max_grad_norm, gae_lambda=args.gae_lambda,
        network_factory=network_factory, seed=seed, num_evals=evals + 1, num_eval_envs=args.eval_episodes,
        deterministic_eval=True, progress_fn=progress)
    wall = time.perf_counter() - start
    (t1, s1, m1), (tk, sk, mk) = calls[1], calls[-1]
    rows = [{"impl": "brax", "seed": seed, "env_steps": s, "eval_return": m["eval/episode_reward"]}
            for _, s, m in calls]
    timing = {"wall_s": wall, "run_s": tk - t1, "run_steps": sk - s1, "train_s": mk["training/walltime"]
              - m1["training/walltime"], "steps": sk}
    return rows, timing


def brax_side(args, evals: int, budget: int) -> tuple[list[dict], dict]:
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Brax System", category=UserWarning)
        from brax import envs as brax_envs

        env = brax_envs.get_environment(ENV, backend="mjx")
    rows, timings = [], []
    for seed in range(args.seeds):
        print(f"brax PPO, seed {seed}: {budget:,} env steps, {evals} evaluations", flush=True)
        seed_rows, timing = run_brax(args, seed, evals, budget, env)
        rows += seed_rows
        timings.append(timing)
    total = {k: sum(t[k] for t in timings) for k in timings[0]}
    sps = total["run_steps"] / total["run_s"] if total["run_s"] > 0 else float("nan")
    return rows, {"env_steps_per_s": sps, "brax_sps": total["run_steps"] / total["train_s"],
                  "compile_s": total["wall_s"] - total["steps"] / sps, "wall_s": total["wall_s"]}


def ours_side(args, evals: int, updates: int, budget: int) -> tuple[list[dict], dict]:
    from hydra import compose, initialize_config_dir

    from vrmpo import train
    from vrmpo.cli import _conf_dir
    from vrmpo.config import from_hydra

    overrides = [
        f"env={ENV}", "algo=ppo", "seed=0", f"num_seeds={args.seeds}", f"budget.env_steps={budget}",
        f"algo.num_envs={args.num_envs}", f"algo.rollout_steps={args.rollout_steps}",
        f"algo.epoch_steps={updates * args.num_envs * args.rollout_steps}",
        f"algo.hidden=[{','.join(map(str, args.hidden))}]", f"algo.lr={args.lr}",
        f"algo.gae_lambda={args.gae_lambda}", f"env.gamma={args.gamma}", f"algo.update.epochs={args.epochs}",
        f"algo.update.minibatches={args.minibatches}", f"algo.update.clip={args.clip}",
        f"algo.update.entropy_coef={args.entropy}", f"algo.update.max_grad_norm={args.max_grad_norm or 1e10}",
        f"algo.value_lr={args.lr}", f"algo.value_epochs={args.epochs}",
        f"algo.value_minibatches={args.minibatches}", "algo.normalize_observations=true",
        f"algo.eval_episodes={args.eval_episodes}"]
    print(f"our PPO, {args.seeds} seeds vmapped: {budget:,} env steps each, {evals} evaluations\n  "
          + " ".join(overrides), flush=True)
    lines = []

    def echo(line):
        lines.append(line)
        print(f"  {line}", flush=True)

    start = time.perf_counter()
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    frame = train.run(from_hydra(cfg), Path(args.out) / "ours", echo=echo)
    wall = time.perf_counter() - start
    found = [m for m in map(re.compile(r"compile ([\d.]+)s, run ([\d.]+)s").search, lines) if m]
    compile_s, run_s = (float(g) for g in found[-1].groups()) if found else (float("nan"),) * 2
    last = frame.groupby("seed").env_steps.max().sum()  # env steps of all seeds
    rows = [{"impl": "ours", "seed": int(r.seed), "env_steps": int(r.env_steps),
             "eval_return": r.eval_return_mean} for r in frame.itertuples()]
    return rows, {"env_steps_per_s": last / run_s, "brax_sps": float("nan"), "compile_s": compile_s,
                  "wall_s": wall}


def summarise(returns: pd.DataFrame, timings: dict[str, dict]) -> pd.DataFrame:
    rows = []
    for impl, runs in returns.groupby("impl", sort=False):
        final = runs[runs.env_steps == runs.env_steps.max()].eval_return
        curve = runs[runs.env_steps > 0].groupby("env_steps").eval_return.mean()
        rows.append({"impl": impl, "seeds": runs.seed.nunique(), "env_steps": int(runs.env_steps.max()),
                     "final_mean": final.mean(), "final_std": final.std(ddof=0), "best_mean": curve.max(),
                     **timings[impl]})
    return pd.DataFrame(rows)


def markdown(table: pd.DataFrame, args, evals: int, updates: int, budget: int) -> str:
    head = ("| impl | seeds | env steps per seed | final eval return (mean ± std over seeds) | "
            "best eval return (max of seed mean) | env-steps/s | brax training/sps | compile s | wall s |\n"
            "|---|---|---|---|---|---|---|---|---|\n")
    body = "".join(f"| {r.impl} | {r.seeds} | {r.env_steps:,} | {r.final_mean:.1f} ± {r.final_std:.1f} | "
                   f"{r.best_mean:.1f} | {r.env_steps_per_s:,.0f} | {r.brax_sps:,.0f} | {r.compile_s:.1f} | "
                   f"{r.wall_s:.1f} |\n" for r in table.itertuples()).replace("| nan |", "| - |")
    device = jax.devices()[0]
    return (f"# PPO peer benchmark: brax PPO vs ours, MJX {ENV}\n\n{head}{body}\n"
            f"Budget {budget:,} env steps per seed = {evals} evaluations x {updates} updates x "
            f"{args.num_envs} envs x {args.rollout_steps} steps; {args.minibatches} minibatches x "
            f"{args.epochs} epochs per update; lr {args.lr}, entropy {args.entropy}, gamma {args.gamma}, "
            f"GAE lambda {args.gae_lambda}, clip {args.clip}, hidden {tuple(args.hidden)} ReLU, "
            f"{args.eval_episodes} deterministic evaluation episodes. Timing columns: see "
            "scripts/bench_ppo_peer.py's docstring.\n\n"
            f"Machine: {cpu_name()}, {os.cpu_count()} CPUs, JAX "
            f"{jax.__version__} on {jax.default_backend()} ({device.device_kind}).\n\n"
            f"Command: `{shlex.join(['python', *sys.argv])}`\n")




def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--env-steps", type=int, default=200_000, help="budget per seed (rounded, see above)")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--rollout-steps", type=int, default=32, help="steps per env per update")
    parser.add_argument("--minibatches", type=int, default=4)
    parser.add_argument("--epochs", type=int, default=4, help="passes over each unroll")
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--entropy", type=float, default=1e-2)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--gae-lambda", type=float, default=0.95)
    parser.add_argument("--clip", type=float, default=0.2)
    parser.add_argument("--max-grad-norm", type=float, default=None,
                        help="gradient-norm clip, both sides (default: none, brax's default)")
    parser.add_argument("--hidden", type=int, nargs="+", default=[400, 300])
    parser.add_argument("--evals", type=int, default=10, help="evaluations during training (both sides)")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--only", choices=("brax", "ours", "both"), default="both")
    parser.add_argument("--out", type=Path, default=Path("results/ppo_peer"))
    args = parser.parse_args()
    if args.num_envs % args.minibatches:
        parser.error(f"--num-envs {args.num_envs} must be a multiple of --minibatches {args.minibatches}")
    if args.evals < 2:
        parser.error("--evals must be >= 2 (brax's env-steps/s is timed from the first to the last)")
    evals, updates, budget = schedule(args)
    if budget != args.env_steps:
        print(f"budget rounded to {budget:,} env steps per seed ({evals} evaluations x {updates} updates x "
              f"{args.num_envs * args.rollout_steps} env steps)", flush=True)
    rows, timings = [], {}
    if args.only in ("brax", "both"):
        brax_rows, timings["brax"] = brax_side(args, evals, budget)
        rows += brax_rows
    if args.only in ("ours", "both"):
        our_rows, timings["ours"] = ours_side(args, evals, updates, budget)
        rows += our_rows
    returns = pd.DataFrame(rows)
    table = summarise(returns, timings)
    text = markdown(table, args, evals, updates, budget)
    write_text(args.out / "returns.csv", returns.to_csv(index=False, float_format="%.7g"))
    write_text(args.out / "summary.md", text)
    write_text(args.out / "summary.json", json.dumps(
        {"command": shlex.join(["python", *sys.argv]), "settings": vars(args) | {"out": str(args.out)},
         "budget": budget, "evals": evals, "updates_per_eval": updates,
         "machine": {"processor": cpu_name(), "cpus": os.cpu_count(), "jax": jax.__version__,
                     "device": jax.devices()[0].device_kind},
         "results": [{k: None if isinstance(v, float) and not np.isfinite(v) else v for k, v in r.items()}
                     for r in table.to_dict("records")]}, indent=1) + "\n")
    print(text, flush=True)


if __name__ == "__main__":
    main()
