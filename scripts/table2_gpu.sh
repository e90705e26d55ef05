#!/usr/bin/env bash
# Table 2 on one GPU, accumulated in results/table2: every call adds the cells that are missing there.
#   [ENVS="hopper ..."] [ALGOS="vrmpo ..."] scripts/table2_gpu.sh OUT SECONDS [WORKERS]
# Run from the repository root in an installed environment. WORKERS (default 1) scripts/table2.py
# processes share the GPU, each working through its own (env, algo) cells in turn until SECONDS: on one
# H100, 5 workers each at 1,024,000 env steps x 3 seeds finished no cell in 510 s, so cells run one at a
# time by default (the seeds of a cell are already vmapped). Every epoch is checkpointed: a cell cut off
# by the deadline goes on from its last epoch when this is called again on the same machine, and is
# lost otherwise. The finished cells land in results/table2/runs (cells already there, committed, are
# skipped) and the new ones come out as OUT/table2_runs.tgz, with the workers' logs and the tables of
# everything finished so far.
#
# The protocol (every cell): 1,024,000 env steps per seed = 10 epochs of 102,400, each followed by 10
# deterministic episodes; seeds 0-2 vmapped in one program; E = 256 envs stepped per iteration (4,000
# iterations); D.5's 400-300 nets; the rest as conf/algo/*.yaml.
#   vrmpo (Algorithm 3): 8 learn calls per iteration, each m - 1 = 4 critic and 5 actor steps;
#   td3, ddpg: 32 updates per iteration (batch 256): so all three make 1 critic step per 8 env steps;
#   ppo, trpo: 8-step rollouts of the 256 envs (batches of 2048, as baselines' nsteps), PPO in 32
#   minibatches of 64 for 10 epochs, value fits in 32 minibatches (PPO) or full-batch (TRPO).
set -uo pipefail
out=${1:?usage: scripts/table2_gpu.sh OUT SECONDS [WORKERS]}
seconds=${2:?usage: scripts/table2_gpu.sh OUT SECONDS [WORKERS]}
workers=${3:-1}
table=results/table2
mkdir -p "$table/runs" "$out"
before=$(cd "$table/runs" && ls -d ./*/metrics.csv 2>/dev/null)
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false JAX_COMPILATION_CACHE_DIR=$PWD/.jax_cache
args=(--env-steps 1024000 --seeds 3 --out "$table"
      --override algo.epoch_steps=102400 --override algo.num_envs=256 --override checkpoint.every=1
      --override vrmpo:algo.updates=8 --override td3:algo.updates=32 --override ddpg:algo.updates=32
      --override ppo:algo.rollout_steps=8 --override ppo:algo.update.minibatches=32
      --override ppo:algo.value_minibatches=32 --override trpo:algo.rollout_steps=8)
envs=(${ENVS:-hopper halfcheetah walker2d reacher inverted_pendulum inverted_double_pendulum})
algos=(${ALGOS:-vrmpo td3 ddpg ppo trpo})
cells=()
for env in "${envs[@]}"; do for algo in "${algos[@]}"; do
  compgen -G "$table/runs/${env}_${algo}_seeds*/metrics.csv" > /dev/null || cells+=("$env $algo")
done; done
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader > "$out/gpu.txt" 2>&1
echo "cells to run: ${#cells[@]} (${cells[*]})" | tee "$out/table2_gpu.log"
end=$((SECONDS + seconds))
for ((w = 0; w < workers; w++)); do
  (
    for ((c = w; c < ${#cells[@]} && SECONDS < end; c += workers)); do
      read -r env algo <<< "${cells[c]}"
      echo "worker $w: $env $algo at ${SECONDS}s"
      timeout $((end - SECONDS)) python3 scripts/table2.py "${args[@]}" --envs "$env" --algos "$algo" 2>&1
      echo "worker $w: $env $algo ended (status ${PIPESTATUS[0]}) at ${SECONDS}s"
    done
  ) >> "$out/worker$w.log" 2>&1 &
done
wait
new=$(comm -13 <(echo "$before") <(cd "$table/runs" && ls -d ./*/metrics.csv 2>/dev/null) \
  | sed 's|^\./\(.*\)/metrics.csv$|runs/\1|')
[ -n "$new" ] && tar czf "$out/table2_runs.tgz" -C "$table" --exclude=.checkpoints --exclude=policy.npz $new
python3 scripts/table2.py "${args[@]}" --envs "${envs[@]}" --report-only >> "$out/table2_gpu.log" 2>&1
echo "new cells: $new" >> "$out/table2_gpu.log"
