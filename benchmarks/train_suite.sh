#!/usr/bin/env bash
# Train every benchmarked variant with the frozen `small` preset on one demo file, two at a time (one torch
# thread each: the machine has 2 cores), then export each to assets/checkpoints/<variant> as float16
# weights (the shipped checkpoints; python -m benchmarks.export_checkpoints).
#
#   bash benchmarks/train_suite.sh data/demos_v3.h5 runs/suite [STEPS]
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
DATA=${1:-data/demos_v3.h5}
OUT=${2:-runs/suite}
STEPS=${3:-}
STEPS_ARG=()
if [ -n "$STEPS" ]; then STEPS_ARG=(--steps "$STEPS"); fi
ENCODER=${ENCODER-assets/encoder/encoder.safetensors}
FREEZE=${FREEZE-1}
if [ -n "$ENCODER" ]; then STEPS_ARG+=(--encoder "$ENCODER"); fi
if [ -n "$ENCODER" ] && [ -n "$FREEZE" ]; then STEPS_ARG+=(--freeze-encoder); fi
mkdir -p "$OUT"
# two lanes balanced by measured cost (frozen encoder, 2000 steps side by side on a quiet machine, minutes of
# training after 2-5 min of token caching each, the issue 18 suite of 2026-12-22: pi0.5-Raw 27, Raw 19,
# pi0.5-RGB 18, pi0-Raw 18, MuseVLA 13, RawAdapt 12, the RGB rows 9-11): about 70 min each
LANE_A="pi05-raw musevla-raw musevla"
LANE_B="pi0-raw musevla-rawadapt pi05-rgb musevla-rgb pi0-rgb"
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
