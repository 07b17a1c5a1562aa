#!/usr/bin/env bash
# Reproduce the shipped pretrained policies (jaxnav/policies) from scratch: train each,
# evaluate it on the frozen suites (perfect sensors, ORCA side by side for the
# multi-robot one) and under the robustness sweep, then write its model card.
#
#   bash scripts/train_pretrained.sh [turtlebot3-generalist|multirobot-anyn|all]
#
# OUT (default runs/pretrained) holds the runs, evaluations and cards; SHIP=1 writes the
# cards over the shipped ones in jaxnav/policies instead of OUT/cards. Each training is
# about 30-60 min on a 2-core CPU, each evaluation 10-20 min (README "Pretrained
# policies").
set -euo pipefail
cd "$(dirname "$0")/.."
WHICH=${1:-all}
case "$WHICH" in
    all | turtlebot3-generalist | multirobot-anyn) ;;
    *) echo "error: which policy: turtlebot3-generalist, multirobot-anyn or all (got $WHICH)" >&2
       exit 2 ;;
esac
OUT=${OUT:-runs/pretrained}
mkdir -p "$OUT"
EVAL="python -m jaxnav.eval embedding=none probe=false sensors=perfect"

train() {  # name config: trains, and leaves the trainer's wall time in OUT/name.wall_s
    python -m jaxnav.train config="$2" train.run_dir="$OUT/$1" train.progress=false 2>&1 \
        | tee "$OUT/$1.log"
    sed -n 's/^done: .* env steps in \([0-9.]*\) s.*/\1/p' "$OUT/$1.log" > "$OUT/$1.wall_s"
    # an interrupted training leaves no "done:" line: stop before the evaluations
    [ -s "$OUT/$1.wall_s" ] || { echo "error: $2 did not finish (see $OUT/$1.log)" >&2; exit 1; }
}

card() {  # name checks [picture]: the model card from OUT/name-suites and OUT/name-robust
    local dest=()
    [ "${SHIP:-0}" = 1 ] || dest=("dest=$OUT/cards/$1")
    python scripts/make_model_card.py name="$1" run="$OUT/$1" eval="$OUT/$1-suites" \
        robust="$OUT/$1-robust" check="$2" picture="${3:-auto}" wall_s="$(cat "$OUT/$1.wall_s")" \
        notes="benchmarks/pretrained/$1.md" "${dest[@]}"
}

if [ "$WHICH" = all ] || [ "$WHICH" = turtlebot3-generalist ]; then
    n=turtlebot3-generalist
    train $n configs/turtlebot3_generalist.yaml
    # the same weights with how they follow a global plan when given one (RESULTS rounds
    # 19 and 23: the scan kept 0.1 m clear on the way to the carrot, the pursuit arc to
    # it where that way is clear), as shipped
    python -m jaxnav.export run_dir="$OUT/$n" route=astar:1.5:0.2:0.1:inf:inf:45
    $EVAL policy="$OUT/$n/policy.npz" episodes=200 out="$OUT/$n-suites" \
        suite=random-obstacles,stage1,stage2,stage3,stage4,stage5,turtlebot3-world,rooms,corridor
    $EVAL policy="$OUT/$n/policy.npz" episodes=200 out="$OUT/$n-robust" robustness=true \
        astar=false suite=random-obstacles,turtlebot3-world,rooms,corridor
    # the picture: corridor, the worst suite a TurtleBot3 user meets (stage4 is worse)
    card $n random-obstacles:48,rooms:32 "$OUT/$n-suites/traj_${n}_corridor.png"
fi
if [ "$WHICH" = all ] || [ "$WHICH" = multirobot-anyn ]; then
    n=multirobot-anyn
    train $n configs/multirobot_anyn.yaml
    # the same weights with the lidar returns beyond the goal hidden, behind the
    # velocity filter (0.75 s horizon, RESULTS round 18) and straight to the goal where
    # the way is clear (the model card's "Known failure modes" says why): evaluated and
    # shipped so
    python -m jaxnav.export run_dir="$OUT/$n" hide_beyond_goal=45 \
        velocity_filter=0.75:0.05:0.5 open_space=on
    suites=crossing-1,crossing-2,crossing-4,crossing-6,crossing-10
    suites+=,circle-4,circle-10,circle-20,crowd-5,crowd-10,crowd-20
    $EVAL policy="$OUT/$n/policy.npz" baseline=orca env.dynamics=cadrl episodes=100 astar=false \
        out="$OUT/$n-suites" suite="$suites"
    $EVAL policy="$OUT/$n/policy.npz" episodes=100 out="$OUT/$n-robust" robustness=true \
        astar=false suite=crossing-4,circle-10,crowd-10
    card $n crossing-4:16,circle-10:8
fi
