#!/usr/bin/env bash
# Issue 28's frozen recipe for Table 1: for every ROW and SEED, one model per base task (single-task
# training, benchmarks/per_task.py), each trained in two phases, then one per-task row per (ROW, SEED) and
# Table 1 over them on the report seeds (24 per modality and training seed, the paper's 24) beside the two
# scripted rows.
#
#   bash benchmarks/recipe_suite.sh OUT SEEDS ROW [ROW ...]
#   bash benchmarks/recipe_suite.sh runs/recipe "0 1 2" musevla musevla-rgb      # then the other six rows
#
# Per (row, seed, task), two one-thread lanes side by side (the machine has 2 cores), each step skipped when
# its output exists, so a killed suite resumes where it stopped (a training resumes from its checkpoint):
#   phase 1  python -m benchmarks.studies.choice_learn: the choice alone (text, aux pixel, pointer), 2000 steps
#   phase 2  python -m policies.musevla.train from phase 1's weights: chunk_labels=plan, choice_rows=16,
#            expert_target, wrist_targets=target_start, place_input (the two tasks that place into the basket),
#            4000 steps of the 8000-step cosine (--stop-at)
#   acting   python -m policies.musevla.acting --set anchor_snap=true
# Every row gets the same data, steps, seeds and switches; the rows without a grounded description generate
# one as text (describe_target=true) so every row snaps its estimate to the segmenter's mask alike (the
# config's docstring says why). Measured cost on the 2-core machine (2026-12-25, two lanes): phase 1 about
# 10 min, phase 2 about 30 min (MuseVLA; the raw rows' three sensor images cost more), per task.
#
# Data: OUT/data/<Task>.h5, 150 expert demos (DART noise 0.2, 16-step plans) plus eight-step scene prefixes
# (choice rows: 7200 for ThermalPickPlace, 800 for the others) per task, collected here when missing (about
# 10 min per task, 25 for the thermal one), or linked there by hand from a collection made with the same
# commands.
set -euo pipefail
OUT=${1:?usage: recipe_suite.sh OUT SEEDS ROW [ROW ...]}
SEEDS=${2:?usage: recipe_suite.sh OUT SEEDS ROW [ROW ...]}
shift 2
ROWS=("$@")
[ ${#ROWS[@]} -gt 0 ] || { echo "recipe_suite.sh: name at least one row (policies/musevla/config.py VARIANTS)" >&2; exit 2; }
TASKS=${TASKS:-"ThermalPickPlace-v0 AcousticSearch-v0 RadarBoxOpen-v0"}
ENCODER=${ENCODER:-assets/encoder/encoder.safetensors}
# the recipe's sizes; a smaller value only for a smoke run of the script (tests/test_recipe_suite.py)
# PREFIXES_THERMAL: the thermal rule (which drink is hot, cold or room) takes thousands of scenes to learn:
# with 800 prefixes phase 1 named the target in 24/48 new scenes (chance 42 %), with 7200 in 41/48;
# AcousticSearch and RadarBoxOpen reach 47/48 with 800 (RESULTS.md, issue 28 sections).
PREFIXES_THERMAL=${PREFIXES_THERMAL:-7200}
EPISODES=${EPISODES:-150} PREFIXES=${PREFIXES:-800} P1_STEPS=${P1_STEPS:-2000} STEPS=${STEPS:-8000}
STOP_AT=${STOP_AT:-4000} TRIALS=${TRIALS:-24} PROBE_SEEDS=${PROBE_SEEDS:-48} WORKERS=${WORKERS:-2}
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT/data" "$OUT/logs"

collect() {  # $1 task
  local f="$OUT/data/$1.h5" id="MuseEnvs/$1" n=$PREFIXES
  if [ "$1" = ThermalPickPlace-v0 ]; then n=$PREFIXES_THERMAL; fi
  [ -e "$f" ] && return 0
  muse-bench collect --ids "$id" --episodes "$EPISODES" --noise 0.2 --image-size 64 --workers "$WORKERS" --plan-chunk 16 \
    --out "$f.part" >>"$OUT/logs/collect_$1.log" 2>&1
  muse-bench collect --ids "$id" --episodes "$n" --prefix-steps 8 --noise 0.2 --image-size 64 --workers "$WORKERS" \
    --plan-chunk 16 --seed-offset 600000 --out "$f.part" >>"$OUT/logs/collect_$1.log" 2>&1
  mv "$f.part" "$f"
}

job() {  # $1 row, $2 seed, $3 task
  local row=$1 s=$2 task=$3 id="MuseEnvs/$3" d="$OUT/$1/s$2/$3" log="$OUT/logs/$1_s$2_$3.log"
  local p1=(--set pointer_weight=0.1) p2=(chunk_labels=plan choice_rows=16 pointer_weight=0.1 expert_target=true
    wrist_targets=target_start)
  if [ "$row" != musevla ]; then p1=(--variant "$row" --set pointer_weight=0.1 describe_target=true); p2+=(describe_target=true); fi
  if [ "$task" != RadarBoxOpen-v0 ]; then p2+=(place_input=true); fi  # the radar task places nothing
  mkdir -p "$d"
  if [ ! -f "$d/phase1/config.json" ]; then
    python -m benchmarks.studies.choice_learn --data "$OUT/data/$task.h5" --ids "$id" "${p1[@]}" --steps "$P1_STEPS" \
      --eval-at "$P1_STEPS" --seeds "$PROBE_SEEDS" --train-seed-start 600000 --seed "$s" --save "$d/phase1" >>"$log" 2>&1
  fi
  if [ ! -f "$d/phase2.done" ]; then
    python -m policies.musevla.train --policy "$row" --config small --data "$OUT/data/$task.h5" --out "$d/phase2" \
      --steps "$STEPS" --stop-at "$STOP_AT" --seed "$s" --threads 1 --encoder "$ENCODER" --freeze-encoder \
      --set "${p2[@]}" init_weights="$d/phase1" >>"$log" 2>&1
    touch "$d/phase2.done"
  fi
  if [ ! -f "$d/acting/config.json" ]; then
    python -m policies.musevla.acting --from "$d/phase2" --out "$d/acting" --set anchor_snap=true >>"$log" 2>&1
  fi
}

for t in $TASKS; do collect "$t"; done
JOBS=()
for row in "${ROWS[@]}"; do for s in $SEEDS; do for t in $TASKS; do JOBS+=("$row $s $t"); done; done; done
lane() {  # every other job, from $1
  local i
  for ((i = $1; i < ${#JOBS[@]}; i += 2)); do job ${JOBS[$i]}; done
}
lane 0 & A=$!
lane 1 & B=$!
wait $A $B

# Table 1: each training seed of a row plays its own block of 24 report seeds (the k-th seed of SEEDS
# seeds 24k..24k+23 of every task), all under the row's name, so the row pools its trainings and no trial
# seed is played twice; the scripted rows play every block.
IDS=()
for t in $TASKS; do IDS+=("MuseEnvs/$t"); done
NS=$(wc -w <<<"$SEEDS")
for row in "${ROWS[@]}"; do
  k=0
  for s in $SEEDS; do
    r="$OUT/rows/${row}_s$s"
    if [ ! -f "$r/per_task.json" ]; then
      members=()
      for t in $TASKS; do members+=("MuseEnvs/$t=$OUT/$row/s$s/$t/acting"); done
      python -m benchmarks.per_task --out "$r" "${members[@]}"
    fi
    muse-bench eval --policies "$row=$r" --ids "${IDS[@]}" --trials "$TRIALS" --seed-start $((TRIALS * k)) --workers "$WORKERS" \
      --out "$OUT/table1.jsonl" >>"$OUT/logs/eval.log" 2>&1
    k=$((k + 1))
  done
done
muse-bench eval --policies expert expert-random --ids "${IDS[@]}" --trials $((TRIALS * NS)) --workers "$WORKERS" \
  --out "$OUT/table1.jsonl" >>"$OUT/logs/eval.log" 2>&1
muse-bench table "$OUT/table1.jsonl"
