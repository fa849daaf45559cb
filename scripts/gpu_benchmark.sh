#!/usr/bin/env bash
# BYOL pretraining's speed on a GPU, aurl against PyTorch on the same GPU, in one short call.
#
#   scripts/gpu_benchmark.sh prepare     # here, where Rust builds: into .gpu-bench/
#   scripts/gpu_benchmark.sh run [STEPS] # there, from the repository root, .gpu-bench/ beside it
#
# `prepare` builds the release binary with `--features wgpu` (WGSL kernels; runs on any Vulkan
# GPU and on Mesa's lavapipe) and one with `--features vulkan` (burn's own SPIR-V compiler,
# for Vulkan GPUs only), stripped, with the MuJoCo library they load, and downloads the Vulkan
# loader as Debian packages (a GPU machine without a desktop stack may lack it), all into
# .gpu-bench/, xz-compressed to fit the 64 MiB that travels with a command to a lent device
# machine (the two stripped binaries are 76 and 91 MB before), which a machine without a
# network or Rust needs and nothing else. `run` decompresses them (with xz, or Python's lzma
# where xz is missing).
#
# `run` times, at the paper's width 1 and batch 1 024, on the reference code's crops and on
# whole clips: aurl's step on each binary's GPU device, and PyTorch's on CUDA (`python3` must
# import torch there), each in its own process, with the GPU's memory sampled by nvidia-smi
# while it runs. Each line gives samples/s, peak memory and one task's paper-scale pretraining
# (1 000 epochs over 5 000 clips) projected from them. Where no NVIDIA GPU is found, it runs its
# CPU half instead: the wgpu binary on lavapipe (`--device wgpu:cpu`), at batch 64 and width
# 0.5, which checks the binary and the kernels and says nothing about a GPU's speed. (At width
# 1 the step binds a 192 MiB buffer, over lavapipe's 128 MiB `max_storage_buffer_binding_size`,
# and wgpu refuses it.)
set -euo pipefail
cd "$(dirname "$0")/.."
out=.gpu-bench
mode="${1:-}"
steps="${2:-5}"

prepare() {
  rm -rf "$out"
  mkdir -p "$out/bin" "$out/deb" "$out/mujoco"
  for feature in wgpu vulkan; do
    cargo build --release --quiet --features "$feature"
    strip -o "$out/bin/aurl-$feature" target/release/aurl
  done
  # The soname the binaries load, once (not the unversioned link beside it).
  cp -L .mujoco/3.17.0/lib/libmujoco.so.3.17.0 "$out/mujoco/"
  xz -T0 -6 "$out"/bin/aurl-* "$out"/mujoco/*
  (cd "$out/deb" && apt-get download libvulkan1 >/dev/null)
  du -sh "$out"
}

# Writes `$1` decompressed beside it, without the `.xz`.
unpack() {
  if command -v xz >/dev/null; then
    xz -dkf "$1"
  else
    python3 -c 'import lzma, shutil, sys
with lzma.open(sys.argv[1]) as src, open(sys.argv[1][:-3], "wb") as dst:
    shutil.copyfileobj(src, dst)' "$1"
  fi
}

# The most memory any process used on GPU 0 while `$@` ran, MiB.
with_gpu_memory() {
  local log
  log=$(mktemp)
  nvidia-smi --query-gpu=memory.used --format=csv,noheader,nounits -lms 100 >"$log" &
  local sampler=$!
  local status=0
  "$@" || status=$?
  kill "$sampler" 2>/dev/null || true
  wait "$sampler" 2>/dev/null || true
  echo "  GPU memory in use at most: $(sort -n "$log" | tail -1) MiB (nvidia-smi, every 100 ms)"
  rm -f "$log"
  return "$status"
}

run() {
  for packed in "$out"/bin/*.xz "$out"/mujoco/*.xz; do unpack "$packed"; done
  chmod +x "$out"/bin/aurl-wgpu "$out"/bin/aurl-vulkan
  for deb in "$out"/deb/*.deb; do dpkg -x "$deb" /; done
  ldconfig
  export LD_LIBRARY_PATH="$PWD/$out/mujoco${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
  local icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
  if [[ -f "$icd" && -z "${VK_DRIVER_FILES:-}" ]]; then export VK_DRIVER_FILES="$icd"; fi
  uname -m
  lscpu | grep 'Model name' || true
  if ! command -v nvidia-smi >/dev/null || ! nvidia-smi -L; then
    echo "no NVIDIA GPU: the CPU half only (lavapipe), which says nothing about a GPU's speed"
    for input in crops whole; do
      "$out/bin/aurl-wgpu" benchmark --device wgpu:cpu --input "$input" --batch 64 \
        --width 0.5 --steps 1 --warmup-steps 1
    done
    return
  fi
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
  python3 -c 'import torch; print("PyTorch", torch.__version__, "CUDA", torch.version.cuda)'
  for input in crops whole; do
    echo "== $input, width 1, batch 1 024"
    for feature in wgpu vulkan; do
      local device="$feature"
      echo "aurl $device:"
      with_gpu_memory "$out/bin/aurl-$feature" benchmark --device "$device" --input "$input" \
        --batch 1024 --steps "$steps" --warmup-steps 3 || echo "  aurl on $device failed"
    done
    echo "PyTorch cuda:"
    with_gpu_memory python3 scripts/bench_byol_step.py "$steps" 1 "$input" --batch 1024 \
      --device cuda --warmup-steps 3 --threads 2 || echo "  PyTorch failed"
  done
}

case "$mode" in
  prepare) prepare ;;
  run) run ;;
  *) echo "usage: scripts/gpu_benchmark.sh prepare | run [STEPS]" >&2; exit 2 ;;
esac
