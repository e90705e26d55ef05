#!/usr/bin/env bash
# The Table 2 baselines on the 2-core CPU: the known answers with more seeds than the tests,
# and the Table 2 / Figure 3 tooling end to end on Pendulum, a cheap continuous task. -> OUT_DIR
# (The MuJoCo Table 2 itself needs the GPU: scripts/table2.py --envs <MJX envs>.)
# Usage: scripts/baselines_cpu.sh [OUT_DIR] [OVERRIDE...] [-- TABLE2_ARG...]
# OUT_DIR is relative to the repository root. Each OVERRIDE (Hydra, e.g. num_seeds=2 budget.env_steps=8000)
# is appended to both CartPole vrmpo-train calls; the TABLE2_ARGs after -- are appended to the
# scripts/table2.py call (e.g. --seeds 1 --algos ppo --override ppo:algo.rollout_steps=100). The last of
# a key or option wins, so both win over the settings below; give OUT_DIR to pass any.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results/baselines_cpu}
shift $(($# > 0))
extra=() table2_extra=()
while (($#)) && [[ $1 != -- ]]; do extra+=("$1"); shift; done
(($#)) && shift && table2_extra=("$@")
mkdir -p "$out"
start=$SECONDS
# CartPole-v1 with tuned/cartpole_{ppo,trpo}.yaml, 8 seeds (the tests use 2)
vrmpo-train env=cartpole algo=ppo num_seeds=8 budget.env_steps=20000 hydra.run.dir=$out/cartpole/ppo \
  "${extra[@]}"
vrmpo-train env=cartpole algo=trpo num_seeds=8 budget.env_steps=60000 hydra.run.dir=$out/cartpole/trpo \
  "${extra[@]}"
for a in ppo trpo; do  # one report each: their budgets differ, and a report's x grid stops at the shortest run
  vrmpo-report $out/cartpole/$a --metric eval_return_mean --x env_steps --best-over none --out $out/cartpole/$a/report
done
# Table 2 layout on Pendulum: 10k env steps, 2 seeds, 1000-step epochs. TD3/DDPG use tuned/pendulum_*.yaml
# (1000 random steps, lr 1e-3, batch 100); VRMPO 1000 random steps and 4 envs (as scripts/algorithm3_cpu.sh);
# PPO/TRPO one update per 1000-step epoch.
python scripts/table2.py --envs pendulum --env-steps 10000 --seeds 2 --out $out/pendulum \
  --override algo.epoch_steps=1000 \
  --override vrmpo:algo.start_steps=1000 --override vrmpo:algo.num_envs=4 \
  --override ppo:algo.rollout_steps=1000 --override ppo:algo.update.minibatches=10 \
  --override ppo:algo.value_minibatches=10 --override trpo:algo.rollout_steps=1000 \
  "${table2_extra[@]}"
echo "total $((SECONDS - start)) s"
