# Source this file to get the project environment (bin/setup must have run).
# Every project command (bin/ahis, bin/test, .ci/run) uses it; nobody needs to
# source anything by hand.
#
# Safety default: DDS discovery stays on this machine (localhost only) and the
# domain id is explicit. To make the graph reachable from the lab network set
# AHIS_DISCOVERY_RANGE=SUBNET (and pick AHIS_DOMAIN_ID) deliberately.
_ahis_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
_ahis_venv="$_ahis_root/.venv"
_ahis_ws="$_ahis_root/ros2_ws/install"

export AHIS_ROOT="$_ahis_root"
export VIRTUAL_ENV="$_ahis_venv"
case ":$PATH:" in *":$_ahis_venv/bin:"*) ;; *) export PATH="$_ahis_venv/bin:$PATH" ;; esac

# The ROS wheels re-exec Python once to set LD_LIBRARY_PATH (ros_wheels_bootstrapper);
# we set it here instead, so every process starts once and keeps its PID.
_ahis_ld="$_ahis_venv/lib"
for _d in "$_ahis_venv"/lib/python3.11/site-packages/ros_*.libs "$_ahis_ws"/*/lib; do
  [ -d "$_d" ] && _ahis_ld="$_ahis_ld:$_d"
done
export LD_LIBRARY_PATH="$_ahis_ld${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1

_ahis_pp=""
_ahis_ament="$_ahis_venv"
for _p in "$_ahis_ws"/*/; do
  [ -d "$_p" ] || continue
  _p=${_p%/}
  _ahis_ament="$_p:$_ahis_ament"
  [ -d "$_p/lib/python3.11/site-packages" ] && _ahis_pp="$_p/lib/python3.11/site-packages:$_ahis_pp"
  # --symlink-install leaves an egg-link (a .pth-style pointer PYTHONPATH does not follow)
  for _e in "$_p"/lib/python3.11/site-packages/*.egg-link; do
    [ -f "$_e" ] && _ahis_pp="$(head -n1 "$_e"):$_ahis_pp"
  done
  [ -d "$_p/local/lib/python3.11/dist-packages" ] && _ahis_pp="$_p/local/lib/python3.11/dist-packages:$_ahis_pp"
done
export PYTHONPATH="${_ahis_pp%:}${PYTHONPATH:+:$PYTHONPATH}"
export AMENT_PREFIX_PATH="$_ahis_ament"
export CMAKE_PREFIX_PATH="$_ahis_ament"

export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
# Synchronous DDS writes (rmw_fastrtps's default, pinned so a user's environment does not flip it):
# asynchronous publication moves the send to Fast DDS's thread, and on two cores that made the
# composed loop worse, not better (bin/ahis bench loop / lockstep, alternating, 2026-12-23:
# latency p99 73-101 ms vs 5-8 ms, 14-239 bag gaps vs 0, lockstep 1.10-1.47x vs 1.19-1.91x).
# Set it before sourcing this file to measure the other mode. The real-time rig-loop container
# writes asynchronously all the same (ahis_common.ros.use_asynchronous_writes: the numbers above
# were with shared memory and its DDS threads at normal priority; AHIS_LOOP_PUBLICATION_MODE overrides).
export RMW_FASTRTPS_PUBLICATION_MODE="${RMW_FASTRTPS_PUBLICATION_MODE:-SYNCHRONOUS}"
export ROS_DOMAIN_ID="${AHIS_DOMAIN_ID:-${ROS_DOMAIN_ID:-42}}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${AHIS_DISCOVERY_RANGE:-LOCALHOST}"
export PYTHONUNBUFFERED=1
export MPLBACKEND=Agg
unset _ahis_root _ahis_venv _ahis_ws _ahis_ld _ahis_pp _ahis_ament _d _p _e
