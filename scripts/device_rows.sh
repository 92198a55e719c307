#!/usr/bin/env bash
# One GPU job: the eval table (every config of eval.configs with its default policy, both worlds),
# in LANES processes at once on the one GPU (each gets 1/LANES of its memory):
#
#     OUT=... bash scripts/device_rows.sh [EPISODES] [EVAL_ARGS...]
#
# EPISODES (default 50) per world and config, 1v1fast twice that (its rare diverged episode moves
# the mean by metres); EVAL_ARGS go to every `python -m eval.gazebo_like` (e.g. --filter paper).
# Each config leaves $OUT/<config>/results.json and its log $OUT/<config>.log; BASELINE_ARGS, when
# set, also evaluates 1v1fast's MJX world with those arguments instead, as $OUT/1v1fast_baseline.
set -uo pipefail
out=${OUT:?set OUT to the folder this job leaves its results in}
episodes=${1:-50}
shift $(( $# > 0 ? 1 : 0 ))
lanes=${LANES:-3}
# several jobs of this script at once on one GPU: set XLA_PYTHON_CLIENT_MEM_FRACTION for each lane
export XLA_PYTHON_CLIENT_MEM_FRACTION=${XLA_PYTHON_CLIENT_MEM_FRACTION:-$(python3 -c "print(round(0.9 / $lanes, 2))")}
jobs=("1v1fast $((2 * episodes)) both $*" "5v5 $episodes both $*" "3v1 $episodes both $*"
      "3v3 $episodes both $*" "1v1slow $episodes both $*")
if [ -n "${BASELINE_ARGS:-}" ]; then jobs+=("1v1fast_baseline $((2 * episodes)) mjx $BASELINE_ARGS"); fi
run() {  # NAME EPISODES WORLD ARGS...
    local name=$1 episodes=$2 world=$3; shift 3
    local t0=$(date +%s)
    python3 -m eval.gazebo_like --config "${name%_baseline}" --episodes "$episodes" --world "$world" \
        --out "$out/$name" "$@" > "$out/$name.log" 2>&1
    echo "$name: rc $? in $(( $(date +%s) - t0 )) s"; grep -E "^(surrogate|mjx) " "$out/$name.log"
}
for lane in $(seq 0 $((lanes - 1))); do
    (for i in "${!jobs[@]}"; do
        if [ $((i % lanes)) = "$lane" ]; then run ${jobs[$i]}; fi
    done) &
done
wait
