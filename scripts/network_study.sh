#!/usr/bin/env bash
# How much measurement delay and sample loss the lesson's loop takes: the lesson's study
# (config/lesson_study.yaml, 40 s at 500 Hz) swept over the plant's measurement_delay
# (0 to 200 ticks, 0 to 400 ms) and measurement_dropout (0 to 50%), with the unmodified law
# and with sigma-modification. Each run is the run run_scenario makes on the nodes with the
# same parameters (tested). Writes docs/network_study/{unmodified,sigma}/sweep.{csv,png,json}.
#
#   ./scripts/network_study.sh            # about half a minute; extra arguments go to sweep
set -euo pipefail
cd "$(dirname "$0")/.."
SWEEP=${SWEEP:-.venv/bin/sweep}
GRID=(--params-file config/lesson_study.yaml
      --vary plant.measurement_delay=0:200:41 --vary plant.measurement_dropout=0:0.5:6)
"$SWEEP" "${GRID[@]}" --title 'unmodified law' --output-dir docs/network_study/unmodified "$@"
"$SWEEP" "${GRID[@]}" --vary controller.leakage=sigma --vary controller.leakage_gain=0.01 \
    --title 'sigma-modification' --output-dir docs/network_study/sigma "$@"
