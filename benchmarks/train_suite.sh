#!/usr/bin/env bash
# Train every benchmarked variant with the frozen `small` preset on one demo file, two at a time (one torch
# thread each: the machine has 2 cores), then export each to assets/checkpoints/<variant> as float16
# weights (the shipped checkpoints; python -m benchmarks.export_checkpoints).
#
#   bash benchmarks/train_suite.sh data/demos_v2.h5 runs/small2000 [STEPS]
#
# STEPS (optional) overrides the preset's step count for every variant alike (the budget, not a tuned
# hyperparameter: the same for every row). Every row starts from the same pretrained encoder, kept fixed with
# its tokens cached (issue 18 item 7; RESULTS.md "Encoder pretraining": on the selection task it tied the
# from-scratch encoder, 2/40 each, at half the training time): ENCODER (default the shipped
# assets/encoder/encoder.safetensors, written by python -m policies.musevla.pretrain fit) and FREEZE
# (default 1). ENCODER= (empty) trains every encoder from scratch, the suite before issue 18 item 7;
# FREEZE= (empty) fine-tunes the pretrained one.
# Same data, preset, steps and seed for every variant; only the switches differ (policies/musevla/config.py).
# Each run resumes from its last checkpoint when the script is started again after a kill.
set -euo pipefail
DATA=${1:-data/demos_v2.h5}
OUT=${2:-runs/small2000}
STEPS=${3:-}
STEPS_ARG=()
if [ -n "$STEPS" ]; then STEPS_ARG=(--steps "$STEPS"); fi
ENCODER=${ENCODER-assets/encoder/encoder.safetensors}
FREEZE=${FREEZE-1}
if [ -n "$ENCODER" ]; then STEPS_ARG+=(--encoder "$ENCODER"); fi
if [ -n "$ENCODER" ] && [ -n "$FREEZE" ]; then STEPS_ARG+=(--freeze-encoder); fi
mkdir -p "$OUT"
# two lanes balanced by measured cost (frozen encoder, 2000 steps side by side, minutes of training after
# about 3.5 min of token caching each, issue 18 suite: pi0.5-Raw 34, pi0-Raw 23, RawAdapt 14; the rest
# estimated from their step rates, Raw about 17, MuseVLA 15, pi0.5-RGB 18, the other RGB rows 12-15)
LANE_A="pi05-raw musevla-raw musevla pi0-rgb"
LANE_B="pi0-raw musevla-rawadapt pi05-rgb musevla-rgb"
lane() {
  for v in $1; do
    if [ -f "$OUT/$v.done" ]; then continue; fi
    python -m policies.musevla.train --policy "$v" --config small --data "$DATA" --out "$OUT/$v" \
      "${STEPS_ARG[@]}" >>"$OUT/$v.log" 2>&1
    touch "$OUT/$v.done"
  done
}
lane "$LANE_A" & A=$!
lane "$LANE_B" & B=$!
wait $A $B
python -m benchmarks.export_checkpoints --runs "$OUT" --out assets/checkpoints
