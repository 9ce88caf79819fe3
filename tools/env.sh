# Source me: the flap shell (venv, if used, plus the built workspace).
_flap_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ "${ROS_DISTRO:-}" != "jazzy" ] || [ -n "${FLAP_FORCE_VENV:-}" ]; then
  # shellcheck disable=SC1091
  source "$_flap_root/.venv/bin/activate"
fi
# shellcheck disable=SC1091
source "$_flap_root/install/setup.bash"
unset _flap_root
