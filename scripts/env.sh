# Sourced by study.sh and test.sh: install (bootstrap.sh) and set the environment every run
# needs. DDS stays on the loopback, in a ROS domain of the run's own unless ROS_DOMAIN_ID is set.
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${VENV:-$repo/.venv}
VENV=$venv "$repo/scripts/bootstrap.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
cd "$repo"
