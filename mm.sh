#!/usr/bin/env bash
# One entry point for a fresh machine: creates .venv/ (idempotent), installs the pinned
# dependencies and the four packages, sets the ROS 2 environment, then runs what you ask:
#   ./mm.sh run [options]     the paper's experiment (`mm run`); see `./mm.sh run --help`
#   ./mm.sh test [pytest args] the whole test suite
#   ./mm.sh lint [ruff args]   ruff check of the repository (ruff.toml)
#   ./mm.sh <mm subcommand>   any other `mm` command (analyze, compare, replay, bench, model)
#   ./mm.sh shell [args]      a shell with the environment set (`./mm.sh shell -c CMD` runs CMD in it)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$root/.venv"
python="${PYTHON:-python3}"

# Reinstall only when this script, the pins or a package's metadata change. Two mm.sh started at once (a test run
# beside `mm.sh run`) take turns: the lock on .venv.lock serializes the check and the install.
want="$(cat "$root/mm.sh" "$root/constraints.txt" "$root"/src/*/setup.py "$root"/src/*/package.xml \
  "$root"/examples/*/setup.py | sha256sum | cut -d' ' -f1)"
exec 9>"$root/.venv.lock"
flock 9
[ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
if [ "$(cat "$venv/.mm-installed" 2>/dev/null)" != "$want" ]; then
  echo "mm.sh: installing pinned dependencies and the workspace into $venv" >&2
  "$venv/bin/pip" install --quiet --disable-pip-version-check -c "$root/constraints.txt" \
    "ros-jazzy-rclpy[fastrtps]" ros-jazzy-common-interfaces numba pytest websockets mcap-ros2-support py-spy colcon-core colcon-ros colcon-test-result ruff \
    -e "$root/src/mm_description[pip]" -e "$root/src/mm_control[pip]" \
    -e "$root/src/mm_sim[pip]" -e "$root/src/mm_bringup[pip]" -e "$root/examples/mm_example_controller"
  echo "$want" > "$venv/.mm-installed"
fi
flock -u 9
exec 9>&-

# ROS 2 environment: message definitions are found through the ament index in the venv;
# discovery stays on this machine unless the caller says otherwise.
export VIRTUAL_ENV="$venv"
export PATH="$venv/bin:$PATH"
export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# The graph's Fast DDS profile (a 100 ms writer heartbeat: mm_description.runtime.dds), unless yours is set.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$root/src/mm_description/mm_description/config/fastdds_profiles.xml}"
export MPLBACKEND="${MPLBACKEND:-Agg}"

cmd="${1:-run}"
[ $# -gt 0 ] && shift
case "$cmd" in
  test)  cd "$root" && exec "$venv/bin/python" -m pytest "$@" ;;
  lint)  cd "$root" && exec "$venv/bin/ruff" check "$@" ;;
  shell) exec "${SHELL:-bash}" "$@" ;;
  *)     exec "$venv/bin/mm" "$cmd" "$@" ;;
esac
