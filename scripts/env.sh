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
# Fast DDS profile for raw cameras between processes: a shared-memory segment that carries a
# 3 MB frame whole (the default 512 KB one makes Fast DDS fragment it over UDP and lose about
# half the frames best-effort); UDP restricted to loopback. A profile set by the user wins.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_star_root/config/fastdds_large_data.xml}"
# OpenMP threads that sleep instead of spinning when idle: on cores shared with DDS, rendering
# and other nodes, torch's default spin-wait made a policy chunk ~7x slower (bench/model.py).
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
# Offscreen MuJoCo rendering (software EGL on CPU machines).
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}"
unset _star_root
