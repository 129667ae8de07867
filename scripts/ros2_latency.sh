#!/usr/bin/env bash
# Capture-to-published latency of `tacflow-ros2 sensor` on one core (taskset -c 0), release
# build, a cyclonedds reader subscribed, over loopback in a private network namespace:
#   unshare -n scripts/ros2_latency.sh PYTHON ROS2_BINARY
# PYTHON needs the pip package cyclonedds. Makes s219.avi (320x240) and big.avi (3280x2464)
# from ../shared/samples as docs/sources-and-cameras.md does, replays each at its recorded
# 25 frames/s (--realtime; big.avi through the gelsight-mini preset) and prints the node's
# "receipt to published" line (p50, p99, max over the frames).
set -euo pipefail
PYTHON="$1"
ROS2="$(realpath "$2")"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo"/></Interfaces></General></Domain></CycloneDDS>'
W="$(mktemp -d)"
S="$ROOT/../shared/samples/gsmini-press-slide"
ffmpeg -loglevel error -framerate 25 -i "$S/frame_%04d.png" -c:v mjpeg -q:v 3 "$W/s219.avi"
ffmpeg -loglevel error -framerate 25 -i "$S/frame_%04d.png" -vf scale=3280:2464 -c:v mjpeg -q:v 3 "$W/big.avi"
run() {
  local ns="$1"
  shift
  # A reader on the features topic, so that DDS really sends every message.
  PYTHONPATH="$ROOT/crates/tacflow-ros2/tests" "$PYTHON" -c "
import time, sys
from cyclonedds.domain import DomainParticipant
from cyclonedds.topic import Topic
from cyclonedds.sub import DataReader
from cyclonedds.core import Qos, Policy
from cyclonedds.util import duration
import ros2_types as T
dp = DomainParticipant(0)
r = DataReader(dp, Topic(dp, 'rt$ns/features', T.TactileFeatures),
               qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000)))
end = time.time() + float(sys.argv[1])
n = 0
while time.time() < end:
    n += len(r.take(N=1000)); time.sleep(0.005)
print(f'reader: {n} messages', file=sys.stderr)
" 25 &
  local reader=$!
  taskset -c 0 "$ROS2" sensor "$@" --namespace "$ns" --realtime --wait-subscribers 1 2>&1 | grep "receipt to published"
  wait "$reader"
}
echo "320x240, 25 frames/s (s219.avi):"
run /lat/small "$W/s219.avi"
echo "3280x2464 MJPEG through the gelsight-mini preset (big.avi):"
run /lat/mini "$W/big.avi" --preset gelsight-mini
rm -rf "$W"
