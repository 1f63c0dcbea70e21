#!/usr/bin/env bash
# Install (scripts/bootstrap.sh) and run the benchmark (about an hour with every section and
# rate; --sections and --rates choose fewer) with the lesson's own program as the reference
# of its core section (benchmarks/lesson_program.py); extra
# arguments go to it, e.g. --markdown benchmark.md, --sections core,lockstep, --rates 500,1000,
# --lesson FILE.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exec "$venv/bin/python" "$repo/benchmarks/lesson_program.py" "$@"
