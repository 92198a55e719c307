#!/usr/bin/env bash
# One GPU job: fine-tune the 1v1fast policy with the proximity term (rl/task/rewards.py), then evaluate
# it in both worlds beside the shipped policy on the same episodes (MJX):
#
#     OUT=... bash scripts/device_1v1fast.sh [WEIGHT] [MINUTES] [EPISODES] [INIT]
#
# WEIGHT (default 0.3) ramps from NEAR m (whole; default 50) to FAR m (none; default 150); training stops after MINUTES
# (default 4.3; 0: no training, INIT is evaluated as it is) with a checkpoint in $OUT/run; EPISODES (default 100) per world and seed. SEEDS
# (default "0") are the eval seeds; SHIPPED=0 skips the shipped policy's eval.
set -uo pipefail
out=${OUT:?set OUT to the folder this job leaves its results in}
weight=${1:-0.3}
minutes=${2:-4.3}
episodes=${3:-100}
init=${4:-policies/1v1fast.msgpack}
task="{\"reward_kind\":\"tracking\",\"target_speed\":0.6,\"horizon\":1024,\"proximity_weight\":$weight,\"proximity_near\":${NEAR:-50.0},\"proximity_far\":${FAR:-150.0}}"
t0=$(date +%s)
if [ "$minutes" = 0 ]; then  # no training: evaluate INIT as it is
    mkdir -p "$out/run" && cp "$init" "$out/run/checkpoint.msgpack"
else
    # the preset 1v1_near (rl/learn/presets.py) with this weight; the 2026-12-16 run was 1v1_h1024 with the same
    # learning-rate overrides, which that preset now holds
    python3 -m rl.learn.train --preset 1v1_near --init "$init" --out "$out/run" --minutes "$minutes" \
        --steps 100000000 --eval-envs 0 --set checkpoint_env_state=false "task_params=$task" \
        > "$out/train.log" 2>&1
    echo "train: rc $? in $(( $(date +%s) - t0 )) s"; tail -4 "$out/train.log"
fi
for seed in ${SEEDS:-0}; do
    jobs=("new $out/run/checkpoint.msgpack both")
    if [ "${SHIPPED:-1}" = 1 ]; then jobs+=("shipped policies/1v1fast.msgpack mjx"); fi
    for job in "${jobs[@]}"; do
        set -- $job
        t0=$(date +%s)
        python3 -m eval.gazebo_like --config 1v1fast --policy "$2" --episodes "$episodes" --world "$3" \
            --seed "$seed" --out "$out/e_$1_s$seed" > "$out/e_$1_s$seed.log" 2>&1
        echo "eval $1 seed $seed: rc $? in $(( $(date +%s) - t0 )) s"; grep -E "^(surrogate|mjx) " "$out/e_$1_s$seed.log"
    done
done
