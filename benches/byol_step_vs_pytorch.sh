#!/usr/bin/env bash
# One BYOL step, aurl (`aurl benchmark`) against PyTorch, same model, batch and threads, one
# configuration per process so that each peak memory is its own; prints both lines and the
# throughput ratio.
#
#   benches/byol_step_vs_pytorch.sh [STEPS] [WIDTH] [PYTHON] [DEVICE] [AURL]
#
# PYTHON (default python3) must import torch. DEVICE (default cpu) is aurl's `--device`: on
# `cpu` and `tch` PyTorch runs on the CPU too, 2 threads for both (RAYON_NUM_THREADS for
# burn's kernels, OMP_NUM_THREADS for libtorch's under `tch`, torch.set_num_threads for
# PyTorch's), at batch 256 (crops) and 64 (whole clips); on a GPU device (`wgpu*`, `vulkan*`,
# `cuda*`, `tch-cuda*`) PyTorch runs on CUDA, at the paper's batch 1 024, after 3 warm-up
# steps. AURL (default: built here, release) is the binary to time, for a machine that does
# not build (the GPU script carries one).
set -euo pipefail
cd "$(dirname "$0")/.."
steps="${1:-5}"
width="${2:-1}"
python="${3:-python3}"
device="${4:-cpu}"
aurl="${5:-}"
if [[ -z "$aurl" ]]; then
  features=""
  case "$device" in
    wgpu*) features="--features wgpu" ;;
    vulkan*) features="--features vulkan" ;;
    tch*) features="--features tch" ;;
    cuda*) features="--features cuda" ;;
  esac
  # shellcheck disable=SC2086
  cargo build --release --quiet $features
  aurl=target/release/aurl
fi
case "$device" in
  cpu | tch) torch_device=cpu; batches=(256 64); warmup=1 ;;
  *) torch_device=cuda; batches=(1024 1024); warmup=3 ;;
esac
i=0
for config in crops whole; do
  batch="${batches[$i]}"
  i=$((i + 1))
  ours=$(RAYON_NUM_THREADS=2 OMP_NUM_THREADS=2 "$aurl" benchmark --device "$device" \
    --input "$config" --batch "$batch" --width "$width" --steps "$steps" \
    --warmup-steps "$warmup" | tail -1)
  theirs=$("$python" scripts/bench_byol_step.py "$steps" "$width" "$config" --threads 2 \
    --batch "$batch" --device "$torch_device" --warmup-steps "$warmup" | tail -1)
  echo "aurl:    $ours"
  echo "PyTorch: $theirs"
  rate() { sed -E 's/.* ([0-9.]+) samples\/s.*/\1/' <<<"$1"; }
  awk -v a="$(rate "$ours")" -v b="$(rate "$theirs")" -v c="$config" \
    'BEGIN { printf "%s: aurl / PyTorch = %.2f\n", c, a / b }'
done
