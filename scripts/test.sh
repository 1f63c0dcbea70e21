#!/usr/bin/env bash
# Install (scripts/bootstrap.sh) and run the whole test suite; extra arguments go to pytest
# (e.g. -m "not slow" for the quick part, -k lockstep -x). Every test has a timeout of its
# own (pytest.ini); the whole run is killed after 50 minutes whatever happens.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exec timeout --signal=KILL 3000 "$venv/bin/python" -m pytest -p no:cacheprovider \
  --durations=10 "$@"
