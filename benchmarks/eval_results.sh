#!/bin/bash
# The evaluation tables of benchmarks/RESULTS.md: the shipped policies against the
# straight, ORCA and DWA baselines on the frozen suites, and the robustness sweeps.
#   bash benchmarks/eval_results.sh RUNS_DIR [OUT]   (RUNS_DIR holds sac/, ppo/, ppo_circle_swap/)
set -euo pipefail
R=${1:?directory with the sac, ppo and ppo_circle_swap runs}
OUT=${2:-benchmarks/out/eval}
E=${EPISODES:-300}
python -m jaxnav.eval policy=$R/sac,$R/ppo baseline=straight,orca,dwa episodes=$E \
  suite=random-obstacles,stage1,stage2,stage3,stage4,stage5,turtlebot3-world,rooms,corridor,crowd-5,crowd-10,replay \
  embedding=none out=$OUT/single
python -m jaxnav.eval policy=$R/sac,$R/ppo suite=random-obstacles robustness=true episodes=500 \
  out=$OUT/robust-single
python -m jaxnav.eval policy=$R/ppo_circle_swap suite=crossing-4 robustness=true episodes=300 \
  out=$OUT/robust-multi
# the multi-robot policy's robots (cadrl, holonomic) for the baselines too; DWA is for
# differential drive only
python -m jaxnav.eval policy=$R/ppo_circle_swap baseline=straight,orca env.dynamics=cadrl \
  episodes=${EPISODES_MULTI:-100} suite=circle-4,circle-6,circle-10,circle-20,crossing-2,crossing-4,crossing-6,crossing-10 \
  embedding=none out=$OUT/multi
