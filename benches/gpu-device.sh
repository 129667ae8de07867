#!/usr/bin/env bash
# benches/gpu-device.sh: measures the GPU backend of tacflow on this machine's GPU, with the CPU
# backend beside it, and prints one markdown table (the rows of the README's benchmark table).
#
#   benches/gpu-device.sh                      # 300 frames a size: a real GPU, a few minutes
#   TACFLOW_BENCH_FRAMES=10 benches/gpu-device.sh   # a quick run (e.g. lavapipe)
#
# For each frame size it builds nothing more and runs `tacflow bench --backend both --markdown
# --batch ...` (release build, made first):
#   - latency: one frame at a time, upload to readback (median, p99, max) and frames/s;
#   - pipelined: 3 frames in flight (frames/s);
#   - batched: lone frames, N frames per submission and readback (rows `gpu batch N`, whose
#     latency columns are those of a whole batch), and the least-squares fit batch time =
#     fixed + per_frame * N (row `gpu batch fit`: the fixed cost per submission, the cost per
#     frame);
#   - the CPU backend on the same frames (rows `cpu`).
#
# Environment:
#   TACFLOW_BENCH_FRAMES   timed frames per size and mode (default 300)
#   TACFLOW_BENCH_SIZES    frame sizes (default "320x240 640x480 3280x2464")
#   TACFLOW_BENCH_BATCHES  batch sizes (default 1,2,4,8,16,32)
#   WGPU_ADAPTER_NAME, WGPU_BACKEND, WGPU_POWER_PREF   which adapter wgpu opens
#   CARGO_TARGET_DIR       where cargo builds (default target/)
#
# Fails (exit 1, with a banner) when no GPU adapter opens. A software adapter (lavapipe,
# llvmpipe: wgpu device type Cpu) is measured, with a notice that it is not a GPU.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
frames=${TACFLOW_BENCH_FRAMES:-300}
sizes=${TACFLOW_BENCH_SIZES:-"320x240 640x480 3280x2464"}
batches=${TACFLOW_BENCH_BATCHES:-1,2,4,8,16,32}

cargo build --release --locked -p tacflow-cli >&2
bin="${CARGO_TARGET_DIR:-$root/target}/release/tacflow"

# The adapter: one GPU frame, or a loud failure.
if ! probe=$("$bin" bench --backend gpu --frames 1 --size 320x240 --json 2>&1); then
    {
        echo "!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!"
        echo "!!! gpu-device.sh: no GPU adapter opened; nothing was measured."
        echo "!!! $probe"
        echo "!!! Install the GPU's Vulkan (or Metal / DX12) driver, or pick an adapter"
        echo "!!! with WGPU_ADAPTER_NAME / WGPU_BACKEND."
        echo "!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!"
    } >&2
    exit 1
fi
adapter=$(printf '%s' "$probe" | sed -n 's/.*"adapter":{\([^}]*\)}.*/\1/p')
echo "gpu-device.sh: adapter ${adapter:-unknown}" >&2
case "$adapter" in
*'"device_type":"Cpu"'*)
    echo "gpu-device.sh: NOTICE: this adapter is a software rasteriser (device type Cpu), not a GPU" >&2
    ;;
esac

echo "| size | backend | device | median | p99 | max | frames/s | pipelined frames/s |"
echo "|---|---|---|---|---|---|---|---|"
for size in $sizes; do
    echo "gpu-device.sh: $size, $frames frames, batches $batches" >&2
    "$bin" bench --backend both --size "$size" --frames "$frames" --batch "$batches" --markdown
done
echo
echo "Machine: $(uname -srm); cpu rows: the CPU backend on the CPU named in their device column."
echo "Latency columns: one frame (cpu, gpu) or one whole batch (gpu batch N), upload to readback;"
echo "gpu batch fit: batch time = fixed + per frame * N (least squares over the batch rows)."
