# Source this file (bash/zsh) to use the project's virtual environment:
#   source scripts/env.sh
# It exports what the PyPI ROS 2 wheels need and keeps DDS on this machine.
_star_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
export STAR_ROOT="$_star_root"
export VIRTUAL_ENV="$_star_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# The ament index of the wheels lives in the venv prefix (share/<pkg>/msg, ...).
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# DDS discovery never leaves loopback (DESIGN section 7).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Offscreen MuJoCo rendering (software EGL on CPU machines).
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}"
unset _star_root
