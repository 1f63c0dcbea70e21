#!/usr/bin/env bash
# Install (scripts/bootstrap.sh) and run the lesson's numerical study on the nodes; results go
# to results/ (results.csv, results.png, summary.json). Extra arguments go to run_scenario.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${VENV:-$repo/.venv}
VENV=$venv "$repo/scripts/bootstrap.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
cd "$repo"
exec "$venv/bin/run_scenario" --params-file "$repo/config/lesson_study.yaml" \
  --output-dir "$repo/results" "$@"
