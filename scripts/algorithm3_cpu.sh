#!/usr/bin/env bash
# Algorithm 3 (algo=vrmpo on continuous actions) learning on the 2-core CPU: Pendulum (gymnax) for
# p in {1.5, 2, 3} and MJX InvertedPendulum, small budgets. Writes OUT_DIR (default results/algorithm3_cpu/).
# Usage: scripts/algorithm3_cpu.sh [OUT_DIR] [OVERRIDE...]   (about 15 minutes on 2 CPU cores)
# OUT_DIR is relative to the repository root. Each OVERRIDE (Hydra, e.g. num_seeds=1 budget.env_steps=4000)
# is appended to both vrmpo-train calls, so it wins over the settings below; give OUT_DIR to pass any.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results/algorithm3_cpu}
extra=("${@:2}")
rm -rf "$out/runs"
mkdir -p "$out"
common=(algo=vrmpo algo.num_envs=4 algo.memory=100000 num_seeds=2)
vrmpo-train env=pendulum "${common[@]}" budget.env_steps=12000 algo.epoch_steps=1000 algo.start_steps=1000 \
  "sweep.p=[1.5,2,3]" hydra.run.dir="$out/runs/pendulum" "${extra[@]}" | tee "$out/pendulum.log"
vrmpo-train env=inverted_pendulum "${common[@]}" budget.env_steps=20000 algo.epoch_steps=2000 \
  algo.start_steps=2000 hydra.run.dir="$out/runs/inverted_pendulum" "${extra[@]}" \
  | tee "$out/inverted_pendulum.log"
for env in pendulum inverted_pendulum; do
  vrmpo-report "$out/runs/$env" --out "$out/$env" --metric eval_return_mean --x env_steps --best-over none
  cp "$out/runs/$env/metrics.csv" "$out/$env/metrics.csv"
done
