# Sourced by study.sh, test.sh and benchmark.sh: install (bootstrap.sh) and set the
# environment every run needs. DDS stays on the loopback, in a ROS domain of the run's own:
# unless ROS_DOMAIN_ID is set, the first id in 1..101 whose lock file no other run holds
# (the lock is held until the command this script execs ends; test/conftest.py uses the
# same lock files).
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${VENV:-$repo/.venv}
VENV=$venv "$repo/scripts/bootstrap.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  for id in $(seq 1 101); do
    exec {domain_lock}>"${TMPDIR:-/tmp}/direct_str_ros_domain_$id.lock"
    if flock -n "$domain_lock"; then
      export ROS_DOMAIN_ID=$id
      break
    fi
    exec {domain_lock}>&-
  done
  if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    echo "env.sh: every ROS domain id 1..101 is held by another run" >&2
    exit 1
  fi
fi
echo "env.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery on the loopback only" >&2
cd "$repo"
