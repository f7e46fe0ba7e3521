# Source me (bash): `source env.sh` gives a shell with the venv, the built workspace, the
# `maglev` command and the ROS environment. Discovery stays on this machine unless you set
# ROS_AUTOMATIC_DISCOVERY_RANGE yourself (see README, "Using a network").
_maglev_root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if [ ! -f "$_maglev_root/.venv/bin/activate" ] || [ ! -f "$_maglev_root/install/setup.bash" ]; then
  echo "env.sh: run 'make build' (or 'make test') first" >&2
  return 1 2>/dev/null || exit 1
fi
source "$_maglev_root/.venv/bin/activate"
# the ROS wheels install their ament index into the venv prefix
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
source "$_maglev_root/install/setup.bash"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
# Fast DDS discovery in < 1 s instead of ~3 s (src/maglev_msgs_py/maglev_msgs_py/discovery.py)
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_maglev_root/src/maglev_msgs_py/maglev_msgs_py/fastdds_discovery.xml}"
export PATH="$_maglev_root/bin:$PATH"
unset _maglev_root
