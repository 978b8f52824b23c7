#!/usr/bin/env bash
# Create or refresh .venv from requirements-ros.txt + requirements.txt and install the four
# packages editable.
# Idempotent: does nothing when the requirements and package manifests are unchanged.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
python="${PYTHON:-python3}"
venv="$root/.venv"
packages=(src/star_msgs_py src/star_teleop src/star_sim_bridge src/star_policy)
# Installed without its dependencies: it pins numpy<2 but runs on requirements.txt's numpy 2.4;
# its runtime packages (msgpack, websockets, typing_extensions) are in requirements.txt.
nodeps=(openpi-client==0.1.2)

stamp_inputs() {
  cat requirements-ros.txt requirements.txt
  echo "${nodeps[@]}"
  for p in "${packages[@]}"; do cat "$p/setup.py" "$p/setup.cfg" "$p/package.xml"; done
}
want="$(stamp_inputs | sha256sum | cut -d' ' -f1)"
stamp="$venv/.star-setup-stamp"

if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating $venv"
  "$python" -m venv "$venv"
fi
echo "[setup] installing pinned requirements into $venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check setuptools==79.0.1
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements-ros.txt -r requirements.txt
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps "${nodeps[@]}"
for p in "${packages[@]}"; do
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e "$p"
done
echo "$want" > "$stamp"
echo "[setup] done"
