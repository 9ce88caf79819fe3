# Source me: the flap shell (venv, if used, plus the built workspace).
_flap_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ "${ROS_DISTRO:-}" != "jazzy" ] || [ -n "${FLAP_FORCE_VENV:-}" ]; then
  # shellcheck disable=SC1091
  source "$_flap_root/.venv/bin/activate"
elif [ -x "$_flap_root/.venv/bin/python" ]; then
  # a ROS 2 Jazzy install: the .venv holds only what the distribution lacks (tools/setup.sh);
  # on PYTHONPATH the system Python of `ros2 run` and `ros2 launch` sees it too
  # shellcheck disable=SC1091
  source "$_flap_root/.venv/bin/activate"
  _flap_site=$("$_flap_root/.venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
  export PYTHONPATH=$_flap_site${PYTHONPATH:+:$PYTHONPATH}
  unset _flap_site
fi
# shellcheck disable=SC1091
source "$_flap_root/install/setup.bash"
unset _flap_root
