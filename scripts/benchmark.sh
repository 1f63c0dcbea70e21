#!/usr/bin/env bash
# Install (scripts/bootstrap.sh) and run the benchmark (about 7 minutes); extra arguments go
# to it, e.g. --markdown benchmark.md, --sections core,lockstep, --rates 500,1000.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exec "$venv/bin/benchmark" "$@"
