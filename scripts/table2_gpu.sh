#!/usr/bin/env bash
# Table 2 on the GPU machine as a resumable sweep (issue 6). One device command runs this from the
# repository root after installing .whl (../shared/device/README.md):
#   [ENVS="hopper ..."] [ALGOS="vrmpo ..."] scripts/table2_gpu.sh OUT SECONDS [WORKERS]
# WORKERS (default 5) scripts/table2.py processes share the GPU, each working through its own
# (env, algo) cells in turn, until SECONDS; a cell cut off by the deadline is lost, finished cells are
# kept in .gpu_work/table2/runs (kept between calls on a warm machine) and copied to OUT as a tarball,
# with the tables and figure of everything finished so far. Call it again to add the missing cells.
#
# The protocol (every cell): 1,024,000 env steps per seed = 10 epochs of 102,400, each followed by 10
# deterministic episodes; seeds 0-2; E = 256 envs stepped per iteration (4,000 iterations); D.5's
# 400-300 nets; the rest as conf/algo/*.yaml.
#   vrmpo (Algorithm 3): 8 learn calls per iteration, each m - 1 = 4 critic and 5 actor steps;
#   td3, ddpg: 32 updates per iteration (batch 256): so all three make 1 critic step per 8 env steps;
#   ppo, trpo: 8-step rollouts of the 256 envs (batches of 2048, as baselines' nsteps), PPO in 32
#   minibatches of 64 for 10 epochs, value fits in 32 minibatches (PPO) or full-batch (TRPO).
set -uo pipefail
out=${1:?usage: scripts/table2_gpu.sh OUT SECONDS [WORKERS]}
seconds=${2:?usage: scripts/table2_gpu.sh OUT SECONDS [WORKERS]}
workers=${3:-5}
work=.gpu_work/table2
mkdir -p "$work"
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false JAX_COMPILATION_CACHE_DIR=$PWD/.gpu_work/jax_cache
args=(--env-steps 1024000 --seeds 3 --out "$work"
      --override algo.epoch_steps=102400 --override algo.num_envs=256
      --override vrmpo:algo.updates=8 --override td3:algo.updates=32 --override ddpg:algo.updates=32
      --override ppo:algo.rollout_steps=8 --override ppo:algo.update.minibatches=32
      --override ppo:algo.value_minibatches=32 --override trpo:algo.rollout_steps=8)
envs=(${ENVS:-hopper walker2d halfcheetah reacher inverted_pendulum inverted_double_pendulum})
algos=(${ALGOS:-vrmpo td3 ddpg ppo trpo})
cells=()
for env in "${envs[@]}"; do for algo in "${algos[@]}"; do cells+=("$env $algo"); done; done
end=$((SECONDS + seconds))
for ((w = 0; w < workers; w++)); do
  (
    for ((c = w; c < ${#cells[@]} && SECONDS < end; c += workers)); do
      read -r env algo <<< "${cells[c]}"
      timeout $((end - SECONDS)) python3 scripts/table2.py "${args[@]}" --envs "$env" --algos "$algo" \
        >> "$work/worker$w.log" 2>&1
    done
  ) &
done
wait
python3 scripts/table2.py "${args[@]}" --report-only > "$work/report.log" 2>&1
tar czf "$out/table2_gpu.tgz" -C "$work" --exclude=jax_cache .
cp "$work/report.log" "$out/"
