#!/usr/bin/env bash
# Runs the ROS 2 node tests (test_nodes.py) with PYTHON in a private network namespace:
#   unshare -n crates/tacflow-ros2/tests/run_in_netns.sh PYTHON [PYTEST ARGS...]
# Only loopback exists there; it gets multicast and the 224.0.0.0/4 route DDS discovery needs,
# and cyclonedds is told to use it. Nothing leaves the namespace.
set -euo pipefail
PYTHON="$1"
shift
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo"/></Interfaces></General></Domain></CycloneDDS>'
cd "$(dirname "$0")"
exec "$PYTHON" -m pytest test_nodes.py -p no:cacheprovider "$@"
