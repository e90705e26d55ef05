"""Benchmark: training throughput on one MJX task against raw stepping and brax's own PPO and SAC, one process.

Everything runs in the same process on the same device, one program at a time, at the same batch of E envs
(``--num-envs``, the batch of the GPU Table 2 runs, scripts/table2_gpu.sh):

  raw        - jit(scan(vmap(env.step))) of E envs (and of E x S for each S in ``--seeds``) with uniform
               random actions: the ceiling for any trainer at that batch;
  ours       - vrmpo-train's program for ``--algos`` (default vrmpo, td3, ppo) with S seeds vmapped, for S = 1
               and (``--seed-algos``, default vrmpo and ppo) each S in ``--seeds``: 2 epochs, learning from the first step, one evaluation episode per epoch
               (included in the time). Off-policy: E envs per iteration, ``--updates`` learn calls per
               iteration (vrmpo: ``--updates`` / algo.inner_steps, so its critic steps per env step match);
               PPO: E envs x ``--rollout-steps`` per update, ``--minibatches`` x ``--epochs``;
  brax_ppo   - ``brax.training.agents.ppo.train``, the same E, unroll, minibatches, epochs and 400-300 nets;
  brax_sac   - ``brax.training.agents.sac.train``, the same E, ``--updates`` gradient updates per env step
               batch (its ``grad_updates_per_step``), batch 256, 400-300 nets.

Figures: env steps/s (all seeds together; per seed = that / S), compile seconds (ours: lower + compile of
the whole program; brax: its first epoch's wall time minus a steady epoch's, i.e. compile and setup), and
brax's own ``training/sps`` (training only, evaluations excluded). Rows stream to ``OUT/bench.jsonl``;
``OUT/bench.md`` is the table, with the device, the command line and the settings.

    python scripts/bench_gpu.py --out results/bench_gpu                      # the GPU run (scripts/table2_gpu.sh)
    python scripts/bench_gpu.py --env inverted_pendulum --num-envs 8 --seeds 1 2 --iterations 4 \\
        --parts raw ours --out /tmp/bench                                     # a CPU smoke test
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import json
import shlex
import sys
import time
import warnings
from pathlib import Path

import bench_mjx  # scripts/: raw_steps_per_second
import bench_ppo_peer  # scripts/: installs brax's device_put_replicated shim; write_atomic, cpu_name
import jax
from hydra import compose, initialize_config_dir

from vrmpo import envs
from vrmpo.algos.forms import EPOCH_FORMS
from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra
from vrmpo.results import write_text
from vrmpo.train import make_grid

PARTS = ("raw", "ours", "brax_ppo", "brax_sac")
HIDDEN = (400, 300)


def _overrides(args, algo: str, seeds: int) -> list[str]:
    common = [f"env={args.env}", f"algo={algo}", f"num_seeds={seeds}", "algo.eval_episodes=1",
              f"algo.num_envs={args.num_envs}"]
    if algo == "ppo":
        epoch = args.num_envs * args.rollout_steps * args.iterations
        return common + [f"algo.rollout_steps={args.rollout_steps}", f"algo.epoch_steps={epoch}",
                         f"budget.env_steps={2 * epoch}", f"algo.update.minibatches={args.minibatches}",
                         f"algo.update.epochs={args.epochs}", f"algo.value_minibatches={args.minibatches}",
                         f"algo.value_epochs={args.epochs}"]
    epoch = args.num_envs * args.iterations
    updates = max(1, args.updates // args.inner_steps) if algo == "vrmpo" else args.updates
    extra = [f"algo.inner_steps={args.inner_steps}"] if algo == "vrmpo" else []
    return common + extra + [f"algo.epoch_steps={epoch}", f"budget.env_steps={2 * epoch}", "algo.start_steps=0",
                             f"algo.updates={updates}"]


def ours(args, env, algo: str, seeds: int) -> dict:
    overrides = _overrides(args, algo, seeds)
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        run = from_hydra(compose("config", overrides=overrides))
    static = run.static()
    program = EPOCH_FORMS[run.algo.form].make_train(static, env)
    grid = make_grid(run)
    start = time.perf_counter()
    compiled = jax.jit(program.train_grid).lower(grid.keys(), grid.hparams()).compile()
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    jax.block_until_ready(compiled(grid.keys(), grid.hparams()))
    run_s = time.perf_counter() - start
    steps = seeds * static.epochs * static.steps_per_epoch
    return {"part": "ours", "algo": algo, "seeds": seeds, "env_steps_per_s": steps / run_s,
            "per_seed_s": run_s / seeds, "compile_s": compile_s, "run_s": run_s, "env_steps": steps,
            "overrides": " ".join(overrides)}


def _brax_timing(calls: list, name: str, extra: dict) -> dict:
    """From progress calls (s since train() began, env steps, metrics): the evaluation before training,
    then one after each of >= 2 epochs."""
    (_, s0, _), (t1, s1, _), (tk, sk, mk) = calls[0], calls[1], calls[-1]
    steady = (tk - t1) / (sk - s1)  # s per env step, evaluations included
    return {"part": name, "algo": name, "seeds": 1, "env_steps_per_s": 1.0 / steady,
            "brax_training_sps": mk["training/sps"], "compile_s": t1 - (s1 - s0) * steady,
            "run_s": tk - t1, "env_steps": sk - s1, **extra}


def brax_ppo(args, brax_env) -> dict:
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    factory = functools.partial(ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=HIDDEN,
                                value_hidden_layer_sizes=HIDDEN, activation=jax.nn.relu)
    per_epoch = args.num_envs * args.rollout_steps * args.iterations
    calls = []
    start = time.perf_counter()
    ppo.train(environment=brax_env, num_timesteps=3 * per_epoch, num_envs=args.num_envs, episode_length=1000,
              action_repeat=1, learning_rate=3e-4, entropy_cost=0.0, discounting=0.99,
              unroll_length=args.rollout_steps, batch_size=args.num_envs // args.minibatches,
              num_minibatches=args.minibatches, num_updates_per_batch=args.epochs, normalize_observations=True,
              network_factory=factory, seed=0, num_evals=4, num_eval_envs=1, deterministic_eval=True,
              progress_fn=lambda s, m: calls.append((time.perf_counter() - start, int(s), dict(m))))
    return _brax_timing(calls, "brax_ppo", {"settings": f"num_envs={args.num_envs} unroll_length="
                        f"{args.rollout_steps} num_minibatches={args.minibatches} num_updates_per_batch={args.epochs}"})


def brax_sac(args, brax_env) -> dict:
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as sac

    factory = functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=HIDDEN)
    per_epoch = args.num_envs * args.iterations
    calls = []
    start = time.perf_counter()
    sac.train(environment=brax_env, num_timesteps=3 * per_epoch + args.num_envs, num_envs=args.num_envs,
              episode_length=1000, action_repeat=1, learning_rate=3e-4, discounting=0.99, batch_size=256,
              grad_updates_per_step=args.updates, min_replay_size=args.num_envs, max_replay_size=1_000_000,
              normalize_observations=True, network_factory=factory, seed=0, num_evals=4, num_eval_envs=1,
              deterministic_eval=True,
              progress_fn=lambda s, m: calls.append((time.perf_counter() - start, int(s), dict(m))))
    return _brax_timing(calls, "brax_sac", {"settings": f"num_envs={args.num_envs} grad_updates_per_step="
                        f"{args.updates} batch_size=256"})


def markdown(rows: list[dict], args) -> str:
    device = jax.devices()[0].device_kind
    lines = [f"# Training throughput, MJX {args.env}, {args.num_envs} envs per seed, on {device}", "",
             ("| part | algo | seeds | env steps/s (all seeds) | per seed: s for its env steps | compile s | "
             "brax training/sps |"), "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['part']} | {r.get('algo', '-')} | {r['seeds']} | {r['env_steps_per_s']:,.0f} | "
                     f"{r.get('per_seed_s', float('nan')):.2f} | {r['compile_s']:.1f} | "
                     f"{r.get('brax_training_sps', float('nan')):,.0f} |".replace("nan", "-"))
    raw = {r["seeds"]: r["env_steps_per_s"] for r in rows if r["part"] == "raw"}
    lines += ["", "Training as a fraction of raw stepping at the same batch (E x seeds):", ""]
    lines += [f"- {r['algo']} x {r['seeds']} seeds: {r['env_steps_per_s'] / raw[r['seeds']]:.2f}"
              for r in rows if r["part"] != "raw" and r["seeds"] in raw]
    lines += ["", f"Device: {device}; host: {bench_ppo_peer.cpu_name()}; JAX {jax.__version__}.",
              f"Settings: {json.dumps(vars(args) | {'out': str(args.out)})}",
              f"Command: `{shlex.join(['python', *sys.argv])}`", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="hopper")
    parser.add_argument("--num-envs", type=int, default=256, help="E: envs per seed")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--algos", nargs="+", default=["vrmpo", "td3", "ppo"], choices=("vrmpo", "td3", "ddpg",
                                                                                         "ppo", "trpo"))
    parser.add_argument("--seed-algos", nargs="+", default=["vrmpo", "ppo"],
                        help="the --algos also timed at more than one seed")
    parser.add_argument("--parts", nargs="+", default=list(PARTS), choices=PARTS)
    parser.add_argument("--iterations", type=int, default=20, help="iterations (ppo: updates) per epoch")
    parser.add_argument("--updates", type=int, default=32, help="off-policy gradient updates per iteration")
    parser.add_argument("--inner-steps", type=int, default=4, help="vrmpo's m - 1")
    parser.add_argument("--rollout-steps", type=int, default=8)
    parser.add_argument("--minibatches", type=int, default=32)
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--raw-steps", type=int, default=500)
    parser.add_argument("--out", type=Path, default=Path("results/bench_gpu"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    stream = args.out / "bench.jsonl"
    rows = [json.loads(line) for line in stream.read_text().splitlines()] if stream.exists() else []
    done = {(r["part"], r.get("algo"), r["seeds"]) for r in rows}

    def record(row: dict) -> None:
        rows.append(row)
        with stream.open("a") as f:
            f.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)
        write_text(args.out / "bench.md", markdown(rows, args))

    start = time.perf_counter()
    env = envs.make(args.env)
    print(f"{args.env}: env built in {time.perf_counter() - start:.1f}s on {jax.devices()[0].device_kind}",
          flush=True)
    brax_env = None
    for s in args.seeds:  # the 1-seed rows (and brax) first, so a call cut short keeps the main comparison
        if "raw" in args.parts and ("raw", "raw", s) not in done:
            rate, compile_s = bench_mjx.raw_steps_per_second(env, args.num_envs * s, args.raw_steps)
            record({"part": "raw", "algo": "raw", "seeds": s, "env_steps_per_s": rate, "compile_s": compile_s,
                    "per_seed_s": float("nan")})
        for algo in args.algos if "ours" in args.parts else ():
            if ("ours", algo, s) not in done and (s == 1 or algo in args.seed_algos):
                record(ours(args, env, algo, s))
        for part in [p for p in ("brax_ppo", "brax_sac") if p in args.parts and (p, p, s) not in done and s == 1]:
            if brax_env is None:
                with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
                    warnings.filterwarnings("ignore", message="Brax System", category=UserWarning)
                    from brax import envs as brax_envs

                    brax_env = brax_envs.get_environment(args.env, backend="mjx")
            record({"brax_ppo": brax_ppo, "brax_sac": brax_sac}[part](args, brax_env))
    print(markdown(rows, args), flush=True)


if __name__ == "__main__":
    main()
