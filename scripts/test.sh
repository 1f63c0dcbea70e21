#!/usr/bin/env bash
# Install (scripts/bootstrap.sh) and run the whole test suite; extra arguments go to pytest.
# DDS stays on the loopback, in a ROS domain of the run's own unless ROS_DOMAIN_ID is set.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${VENV:-$repo/.venv}
VENV=$venv "$repo/scripts/bootstrap.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
cd "$repo"
exec timeout --signal=KILL 3000 "$venv/bin/python" -m pytest -p no:cacheprovider "$@"
