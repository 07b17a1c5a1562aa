#!/bin/bash
# The failure-bank experiment of benchmarks/RESULTS.md: fine-tune a trained SAC run for
# the same number of steps with and without a failure bank, then compare both on fresh
# hard cases the bank never held.
#   bash benchmarks/failure_bank.sh RUN_DIR [EXTRA_STEPS] [OUT]
set -euo pipefail
RUN=${1:?run directory of a finished sac.yaml run}
EXTRA=${2:-100000}
OUT=${3:-runs/failure-bank}
mkdir -p "$OUT"
# 1. failures of the trained policy on two independent draws of random-obstacles:
#    seed 1 becomes the bank, seed 2 the held-out hard cases
for s in 1 2; do
  python -m jaxnav.eval policy="$RUN" suite=random-obstacles episodes=3000 seed=$s \
    embedding=none probe=false astar=false out="$OUT/base-seed$s"
done
STEPS=$(python -c "import json,sys; print(json.load(open('$RUN/summary.json'))['env_steps'] + $EXTRA)")
# 2. fine-tune: the same run resumed for EXTRA more steps, with and without the bank
for arm in bank plain; do
  rm -rf "$OUT/ft-$arm" && cp -r "$RUN" "$OUT/ft-$arm"
  bank=""
  [ $arm = bank ] && bank="env.scenario.failure_bank=$OUT/base-seed1/failures.npz env.scenario.failure_weight=3"
  python -m jaxnav.train config="$OUT/ft-$arm/config.yaml" train.run_dir="$OUT/ft-$arm" \
    train.resume=true train.total_steps=$STEPS train.progress=false $bank
done
# 3. both fine-tuned policies (and the base) on the held-out hard cases and on a fresh draw
for p in "$RUN" "$OUT/ft-bank" "$OUT/ft-plain"; do
  name=$(basename "$p")
  python -m jaxnav.eval policy="$p" replay="$OUT/base-seed2/failures.npz" embedding=none \
    probe=false astar=false out="$OUT/hard-$name"
  python -m jaxnav.eval policy="$p" suite=random-obstacles episodes=1000 seed=3 \
    embedding=none probe=false astar=false out="$OUT/fresh-$name"
done
