#!/usr/bin/env bash
# One time-limited GPU job of the curriculum, for machines whose files do not persist between jobs
# (each job starts with an empty $OUT and brings back only a few files from it):
#
#     bash scripts/device_curriculum.sh [CARRIED_TAR] [MINUTES] [EVAL_EPISODES]
#
# unpacks CARRIED_TAR (default runs/curriculum.tar: the previous job's $OUT/curriculum.tar, brought
# back) into a work folder, trains the curriculum for MINUTES (default 8.5) from where it stopped
# (without the greedy evaluation per stage: the evaluation at the end covers it), and once every
# stage is finished exports the policies (README rows in export.md) and evaluates each exported
# config, EVAL_EPISODES (default 50) episodes per world. Whatever happened, it leaves the whole work
# folder as $OUT/curriculum.tar (one file: a device job returns at most 8) and the log as
# $OUT/curriculum.log. CURRICULUM_ARGS (e.g. "--only 3v3 --steps 3v3=1474560") go to the training
# command as they are.
set -euo pipefail
carried=${1:-runs/curriculum.tar}
minutes=${2:-8.5}
episodes=${3:-50}
out=${OUT:?set OUT to the folder this job leaves its results in}
work=$(mktemp -d)
mkdir -p "$work/curriculum"
if [ -f "$carried" ]; then tar -xf "$carried" -C "$work"; fi
# (a tar is written even if training fails, so a partial stage's checkpoint is never lost)
trap 'tar -cf "$out/curriculum.tar.part" -C "$work" . && mv "$out/curriculum.tar.part" "$out/curriculum.tar"' EXIT
python3 -m rl.learn.curriculum --out "$work/curriculum" --minutes "$minutes" --eval-envs 0 ${CURRICULUM_ARGS:-} \
    2>&1 | tee -a "$out/curriculum.log"
if python3 -m rl.learn.curriculum --out "$work/curriculum" --export "$work/policies" > "$work/export.md" 2>&1; then
    for policy in "$work"/policies/*.msgpack; do  # one per eval config (rl.learn.curriculum.EXPORT)
        config=$(basename "$policy" .msgpack)
        python3 -m eval.gazebo_like --config "$config" --policy "$policy" \
            --episodes "$episodes" --out "$work/eval/$config" 2>&1 | tee -a "$out/curriculum.log"
    done
else
    cat "$work/export.md"
    echo "curriculum not finished yet; run this job again with $out/curriculum.tar carried back"
fi
