#!/usr/bin/env bash
# Figure 2 (Section 6.1, D.1): MPO with l_p mirror maps, p in {1.1..1.9, 2, 3, 4, 5}, on CartPole, Acrobot
# and MountainCar; 5 seeds, 200 trajectories per run (conf/experiment/figure2.yaml states the budget).
#  1. the preset as shipped: normalised step (NOT in the paper), the paper's lr grid {0.01..0.1}; timed;
#  2. the paper's fixed step, tuned per p over lr in {1e-7..1e-1} (the paper's grid collapses every p);
#  3. the same grid as an ordinary one-job-per-run multirun, on one (env, lr), rows compared with 1.
# Then scripts/figure2_report.py draws Figure 2 and the tables.
# Usage: scripts/figure2.sh [RUNS_DIR] [OUT_DIR] [OVERRIDE...]     (about 45 minutes on a 2-core CPU)
# Each OVERRIDE (Hydra, e.g. env=cartpole algo.lr=0.04 budget.trajectories=8) is appended to every
# vrmpo-train call, so it wins over the preset and the sweeps; give RUNS_DIR and OUT_DIR to pass any.
# Keep cartpole, lr 0.04, p 1.5 and 3 and seeds 0-1 among step 1's runs: step 3 repeats them.
set -euo pipefail
runs=${1:-results/figure2/runs}
out=${2:-results/figure2}
extra=("${@:3}")
start=$(date +%s)
vrmpo-train +experiment=figure2 "hydra.sweep.dir=$runs/normalised" "${extra[@]}"
echo "$(( $(date +%s) - start ))" > "$runs/normalised/wall_seconds.txt"
vrmpo-train +experiment=figure2 algo.step_size=fixed "algo.lr=1e-7,1e-6,1e-5,1e-4,1e-3,1e-2,1e-1" \
  "hydra.sweep.dir=$runs/fixed" "${extra[@]}"
vrmpo-train +experiment=figure2 env=cartpole algo.lr=0.04 sweep.p=null num_seeds=1 \
  "algo.mirror.p=1.5,3" "seed=0,1" "hydra.sweep.dir=$runs/multirun_check" "${extra[@]}"
python "$(dirname "$0")/figure2_report.py" "$runs" "$out"
