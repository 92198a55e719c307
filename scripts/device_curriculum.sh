#!/usr/bin/env bash
# One time-limited GPU job of the curriculum, for machines whose files do not persist between jobs
# (each job starts with an empty $OUT and brings back what it wrote there):
#
#     bash scripts/device_curriculum.sh [CARRIED_DIR] [MINUTES] [CARRIED_CACHE]
#
# copies CARRIED_DIR (default runs/curriculum: the previous job's $OUT/curriculum, brought back) to
# $OUT/curriculum, trains the curriculum for MINUTES (default 8.5) from where it stopped (without the
# greedy evaluation per stage: the evaluation at the end covers it), and once every stage is finished
# exports the policies to $OUT/policies (README rows in $OUT/export.md) and evaluates each exported
# config, 50 episodes per world, into $OUT/eval/<config>/. Compiled programs go to $OUT/jax_cache;
# carry it back as CARRIED_CACHE (default runs/jax_cache) and the resumed stage skips compiling.
set -euo pipefail
carried=${1:-runs/curriculum}
minutes=${2:-8.5}
cache=${3:-runs/jax_cache}
out=${OUT:?set OUT to the folder this job leaves its results in}
mkdir -p "$out/curriculum"
# (files brought back from a device job are read-only)
if [ -d "$carried" ]; then cp -r "$carried"/. "$out/curriculum"/ && chmod -R u+w "$out/curriculum"; fi
mkdir -p "$out/jax_cache"
if [ -d "$cache" ]; then cp -r "$cache"/. "$out/jax_cache"/ && chmod -R u+w "$out/jax_cache"; fi
python3 -m rl.curriculum --out "$out/curriculum" --minutes "$minutes" --eval-envs 0 \
    --compile-cache "$out/jax_cache" 2>&1 | tee "$out/curriculum.log"
if python3 -m rl.curriculum --out "$out/curriculum" --export "$out/policies" > "$out/export.md" 2>&1; then
    for policy in "$out"/policies/*.msgpack; do  # one per eval config (rl.curriculum.EXPORT)
        config=$(basename "$policy" .msgpack)
        python3 -m eval.gazebo_like --config "$config" --policy "$policy" \
            --episodes 50 --out "$out/eval/$config" 2>&1 | tee "$out/eval_$config.log"
    done
else
    echo "curriculum not finished yet; run this job again with $out/curriculum carried back"
fi
