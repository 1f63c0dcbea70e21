#!/usr/bin/env bash
# Install (scripts/bootstrap.sh) and run the lesson's numerical study on the nodes; results go
# to results/ (results.csv, results.png, summary.json). Extra arguments go to run_scenario.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exec "$venv/bin/run_scenario" --params-file "$repo/config/lesson_study.yaml" \
  --output-dir "$repo/results" "$@"
