# Source this file to get a shell where `ros2 run <package> <executable>` works:
#   source ros2_ws/setup.bash
# It puts the project's .venv first on PATH, adds the venv (where the ROS 2 Jazzy wheels
# install their ament index) and the colcon install space to AMENT_PREFIX_PATH, keeps DDS
# on this machine (with the discovery of ros2_ws/fastdds.xml), and picks a default
# ROS_DOMAIN_ID unless one is already set.
_c130_ws="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
_c130_root="$(dirname "$_c130_ws")"
_c130_venv="${C130_VENV:-$_c130_root/.venv}"

if [ ! -x "$_c130_venv/bin/python" ] || [ ! -f "$_c130_ws/install/setup.bash" ]; then
  echo "ros2_ws/setup.bash: run 'make build' in $_c130_root first" >&2
  return 1 2>/dev/null || exit 1
fi

export VIRTUAL_ENV="$_c130_venv"
case ":$PATH:" in *":$_c130_venv/bin:"*) ;; *) export PATH="$_c130_venv/bin:$PATH" ;; esac
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$_c130_venv:"*) ;;
  *) export AMENT_PREFIX_PATH="$_c130_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
# colcon's own script adds the install space to AMENT_PREFIX_PATH and PYTHONPATH.
COLCON_CURRENT_PREFIX="$_c130_ws/install" . "$_c130_ws/install/setup.bash"

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Discovery that spans a graph's start-up (the file says why), unless a profile is set.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_c130_ws/fastdds.xml}"
unset _c130_ws _c130_root _c130_venv
