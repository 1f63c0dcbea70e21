#!/usr/bin/env bash
# Install (scripts/bootstrap.sh) and run the whole test suite; extra arguments go to pytest.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exec timeout --signal=KILL 3000 "$venv/bin/python" -m pytest -p no:cacheprovider "$@"
