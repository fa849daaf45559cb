#!/usr/bin/env bash
# One BYOL step, aurl (burn's flex backend) against PyTorch on the CPU, same model, batch and
# threads, one configuration per process so that each peak memory is its own; prints both
# lines and the throughput ratio.
#
#   benches/byol_step_vs_pytorch.sh [STEPS] [WIDTH] [PYTHON]
#
# PYTHON (default python3) must import torch. Threads: 2 for both (RAYON_NUM_THREADS for
# burn's kernels, torch.set_num_threads for PyTorch's).
set -euo pipefail
cd "$(dirname "$0")/.."
steps="${1:-5}"
width="${2:-1}"
python="${3:-python3}"
cargo build --release --quiet -p aurl-learn --example byol_step
for config in crops whole; do
  ours=$(RAYON_NUM_THREADS=2 target/release/examples/byol_step "$steps" "$width" "$config" | tail -1)
  theirs=$("$python" scripts/bench_byol_step.py "$steps" "$width" "$config" --threads 2 | tail -1)
  echo "aurl:    $ours"
  echo "PyTorch: $theirs"
  rate() { sed -E 's/.* ([0-9.]+) samples\/s.*/\1/' <<<"$1"; }
  awk -v a="$(rate "$ours")" -v b="$(rate "$theirs")" -v c="$config" \
    'BEGIN { printf "%s: aurl / PyTorch = %.2f\n", c, a / b }'
done
