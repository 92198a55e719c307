#!/usr/bin/env bash
# The fleet policies' GPU work, as steps of one resumable job for machines whose files do not
# persist between jobs (each starts with an empty $OUT and brings back a few files of it):
#
#     OUT=... bash scripts/device_fleet.sh STEP [STEP ...]
#
# The work folder is runs/fleet.tar unpacked (the previous job's $OUT/fleet.tar, carried back), and
# is packed again into $OUT/fleet.tar every 100 s and at the end, with the log as $OUT/fleet.log. A step whose
# results are in the folder is skipped, so the same command carries on where the last job stopped.
#   circle   the circle baseline, MJX and surrogate, EPISODES (default 300) episodes, seeds 0 and 1, 3v1 3v3 5v5
#   info     the same for the information-seeking planner (rl.info_planner)
#   particles  the circle's 5v5 tracking on 200 surrogate episodes at 500, 1000, 2000 particles
#   bench    bench/bench_train.py: TransfMAPPO 5v5 at several env counts and particle counts
#   train    PPO from the imitation checkpoint INIT (default policies/warmstart_imitate.msgpack), the
#            preset <row>_ft for each row of STAGES (default 5v5 3v1 3v3; rl.learn.train --init, the
#            critic kept), TRAIN_MINUTES
#            each (default 2.5); a stage's run resumes from its checkpoint in the folder
#   eval     each candidate (the imitation start and the fine-tunes) beside the circle, MJX, EPISODES
#            episodes, seeds 0 and 1, both worlds
# The evaluation steps (circle, info, eval) of one job run as one pool after its other steps, LANES
# (default 3) evaluations sharing the GPU at once; SEEDS (default "0 1") are the eval seeds,
# CONFIGS (default "3v1 3v3 5v5") the rows the circle and eval steps run.
set -uo pipefail
out=${OUT:?set OUT to the folder this job leaves its results in}
episodes=${EPISODES:-300}
lanes=${LANES:-3}
init=${INIT:-policies/warmstart_imitate.msgpack}
work=runs/fleet
mkdir -p "$work"
if [ -f runs/fleet.tar ]; then tar -xf runs/fleet.tar -C "$work"; fi
pack() { tar -cf "$out/fleet.tar.part" -C "$work" . && mv "$out/fleet.tar.part" "$out/fleet.tar"; }
# every 100 s as well, so a job killed at its limit still brings back the checkpoints of <= 2 minutes ago
(while sleep 100; do pack; done) & packer=$!
trap 'kill $packer 2>/dev/null; pack' EXIT
log="$out/fleet.log"
[ -f "$work/fleet.log" ] && cp "$work/fleet.log" "$log"
say() { echo "$(date +%T) $*" | tee -a "$log"; }
export PYTHONUNBUFFERED=1

in_lanes() {  # run the commands given one per line, LANES at a time, each with 1/LANES of the memory
    local frac; frac=$(python3 -c "print(round(0.9 / $lanes, 2))")
    XLA_PYTHON_CLIENT_MEM_FRACTION=$frac xargs -P "$lanes" -I{} bash -c '{}'
}

# The evaluation steps print their commands (one eval each, skipping those with results); a job runs
# the commands of all its evaluation steps as one pool, LANES at a time, after its other steps.
baseline() {  # a scripted planner (rl.baselines) in both worlds, every config and seed
    local name=$1
    mkdir -p "$work/$name"
    for cfg in ${CONFIGS:-3v1 3v3 5v5}; do for seed in ${SEEDS:-0 1}; do
        d="$work/$name/${cfg}_s$seed"
        [ -f "$d/results.json" ] || echo "python3 -m eval.gazebo_like --config $cfg --policy $name --world both --episodes $episodes --seed $seed --out $d > $d.log 2>&1; echo $name $cfg s$seed rc \$?"
    done; done
}

evals_circle() { baseline circle; }
evals_info() { baseline info; }

step_particles() {
    mkdir -p "$work/particles"
    for p in 500 1000 2000; do
        d="$work/particles/p$p"
        [ -f "$d/results.json" ] || python3 -m eval.gazebo_like --config 5v5 --policy circle --world surrogate \
            --episodes 200 --particles $p --out "$d" > "$d.log" 2>&1
        grep -H "^surrogate " "$d.log" | tee -a "$log"
    done
}

step_bench() {
    [ -f "$work/bench_train.json" ] || python3 -m bench.bench_train --out "$work/bench_train.json" --networks transformer --presets 5v5 \
        --num-envs 384,2048 --updates 2 --repeats 2 2>&1 | tee -a "$log"
    for p in 1000 500; do
        [ -f "$work/bench_train_p$p.json" ] || python3 -m bench.bench_train --out "$work/bench_train_p$p.json" --networks transformer --presets 5v5 \
            --num-envs 2048 --updates 2 --repeats 2 \
            --set "task={\"n_agents\":5,\"n_targets\":5,\"target_view\":\"assigned\",\"n_particles\":$p}" 2>&1 | tee -a "$log"
    done
}

step_train() {
    for stage in ${STAGES:-5v5 3v1 3v3}; do
        python3 -m rl.learn.train --preset "${stage}_ft" --init "$init" --out "$work/ppo/$stage" --minutes "${TRAIN_MINUTES:-2.5}" \
            --eval-envs 0 --results "$work/ppo/results.jsonl" --plot "$work/ppo/learning_$stage.png" \
            --set checkpoint_env_state=false 2>&1 | tee -a "$log"
    done
}

evals_eval() {
    mkdir -p "$work/eval"
    for cfg in ${CONFIGS:-3v1 3v3 5v5}; do
        for cand in imitate "ppo_$cfg"; do
            if [ "$cand" = imitate ]; then ckpt=$init; else ckpt="$work/ppo/$cfg/checkpoint.msgpack"; fi
            [ -f "$ckpt" ] || continue
            for seed in ${SEEDS:-0 1}; do
                d="$work/eval/${cand}_${cfg}_s$seed"
                [ -f "$d/results.json" ] || echo "mkdir -p $d; python3 -m eval.gazebo_like --config $cfg --policy $ckpt --no-shield --world both --episodes $episodes --seed $seed --out $d > $d.log 2>&1; echo $cand $cfg s$seed rc \$?"
            done
        done
    done
}

pool=()
for step in "$@"; do
    if declare -f "evals_$step" > /dev/null; then pool+=("$step"); continue; fi
    say "step $step"
    "step_$step"
    say "step $step done"
done
if [ ${#pool[@]} -gt 0 ]; then
    say "evaluations ${pool[*]}, $lanes at once"
    for step in "${pool[@]}"; do "evals_$step"; done | in_lanes | tee -a "$log"
    for step in "${pool[@]}"; do
        grep -H -E "^(mjx|surrogate) " "$work/$step"/*.log | tee -a "$log"
    done
    say "evaluations done"
fi
cp "$log" "$work/fleet.log"
