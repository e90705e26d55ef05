#!/usr/bin/env bash
# Table 2 at a reduced budget on the CPU, on Gymnasium's v5 tasks (native MuJoCo), accumulated in OUT
# (default results/table2_cpu) exactly like the GPU table: finished cells are kept and never rerun, so a
# killed call loses only the cell it was in (host-stepped envs keep no checkpoint) and the next call
# goes on with the missing cells.
#   scripts/table2_cpu.sh [OUT] [TABLE2_ARG...]      e.g. scripts/table2_cpu.sh results/table2_cpu --envs hopper
# Run from the repository root in an installed environment. The protocol, the same for every cell:
#   hopper, halfcheetah, walker2d x vrmpo, td3, ddpg, ppo, trpo x seeds 0-2 (vmapped in one program);
#   PPO and TRPO: 200,000 env steps per seed; VRMPO (Algorithm 3), TD3 and DDPG: 30,000, of which the
#   first 10,000 are uniform random actions (a learn call per env step: on 2 cores Algorithm 3 trains
#   2 seeds at ~25-35 env steps/s, TD3 3 seeds at ~100-150, so 200,000 would take over 6 CPU-hours);
#   an evaluation of 10 deterministic episodes every 5,000 env steps; D.5's 400-300 nets; one env; the
#   rest as conf/algo/*.yaml.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results/table2_cpu}
shift $(($# > 0))
off=30000
args=(--env-backend gymnasium --envs hopper halfcheetah walker2d --seeds 3 --env-steps 200000 --out "$out")
for algo in vrmpo td3 ddpg; do
  args+=(--override "$algo:budget.env_steps=$off" --override "$algo:algo.start_steps=10000")
done
start=$SECONDS
python scripts/table2.py "${args[@]}" "$@"
echo "table2_cpu.sh: $((SECONDS - start)) s"
