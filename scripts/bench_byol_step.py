"""One BYOL step in PyTorch, as `aurl benchmark` takes it in aurl.

    python3 scripts/bench_byol_step.py [STEPS] [WIDTH] [crops|whole] [--threads N]
        [--batch N] [--device cpu|cuda] [--warmup-steps N]

The model of `scripts/load_checkpoint.py` (two microphones, the projector on the pooled
features); the online network on both views, the target on both (no gradient), the
symmetric loss 2 - 2 cos, the backward pass, LARS (momentum 0.9, eta 0.001, weight decay
1.5e-6, one-dimensional tensors excluded) and the target's moving average (0.99). Inputs are
fresh normal noise each step: (a) `crops`, 2 x 4 x 14 (batch 256 unless given); (b) `whole`,
2 x 16 x 113 (batch 64). Prints the median of STEPS steps after the warm-up steps (one unless
given), in samples per second, the process's peak resident memory and, on a GPU, the most
memory PyTorch's allocator reserved. Each timed step ends with the device's synchronisation.
Needs torch.
"""
import argparse
import copy
import resource
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_checkpoint import Byol  # noqa: E402

CONFIGS = {"crops": (256, 4, 14), "whole": (64, 16, 113)}


def lars_step(params, buffers, lr, momentum=0.9, eta=0.001, weight_decay=1.5e-6):
    with torch.no_grad():
        for p in params:
            g = p.grad
            if g is None:  # the encoder's last linear layer, which the pooled features skip
                continue
            if p.dim() > 1:
                g = g + weight_decay * p
                w_norm, g_norm = p.norm(), g.norm()
                if w_norm > 0 and g_norm > 0:
                    g = g * (eta * w_norm / g_norm)
            b = buffers.get(p)
            b = g.clone() if b is None else b.mul_(momentum).add_(g)
            buffers[p] = b
            p.sub_(lr * b)


def loss_fn(p, z):
    return (2 - 2 * F.cosine_similarity(p, z, dim=-1)).mean()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("steps", nargs="?", type=int, default=5)
    parser.add_argument("width", nargs="?", type=float, default=1.0)
    parser.add_argument("only", nargs="?", choices=list(CONFIGS))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batch", type=int)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--warmup-steps", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    print(f"PyTorch {torch.__version__} on {device}, {torch.get_num_threads()} threads, "
          f"width {args.width}, {args.steps} timed steps after {args.warmup_steps} warm-up, median")
    for name, (batch, bands, frames) in CONFIGS.items():
        if args.only and args.only != name:
            continue
        batch = args.batch or batch
        model = Byol(mics=2, width=args.width, pooled=True).to(device)
        model.target_encoder = copy.deepcopy(model.online_encoder)
        for p in model.target_encoder.parameters():
            p.requires_grad_(False)
        model.train()
        online = list(model.online_encoder.parameters()) + list(model.online_predictor.parameters())
        buffers = {}
        times = []
        for k in range(args.warmup_steps + args.steps):
            a = torch.randn(batch, 2, bands, frames, device=device)
            b = torch.randn(batch, 2, bands, frames, device=device)
            sync()
            start = time.perf_counter()
            p_a = model.online_predictor(model.online_encoder(a))
            p_b = model.online_predictor(model.online_encoder(b))
            with torch.no_grad():
                z_a, z_b = model.target_encoder(a), model.target_encoder(b)
            loss = loss_fn(p_a, z_b) + loss_fn(p_b, z_a)
            for p in online:
                p.grad = None
            loss.backward()
            lars_step(online, buffers, lr=0.05)
            with torch.no_grad():
                for t, o in zip(model.target_encoder.parameters(), model.online_encoder.parameters()):
                    t.mul_(0.99).add_(o, alpha=0.01)
            sync()
            if k >= args.warmup_steps:
                times.append(time.perf_counter() - start)
        times.sort()
        median = times[len(times) // 2]
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024
        gpu = ""
        if device.type == "cuda":
            gpu = f", {torch.cuda.max_memory_reserved(device) >> 20} MiB device"
        print(f"{name}: batch {batch} of 2 x {bands} x {frames}: {median:.3f} s a step, "
              f"{batch / median:.1f} samples/s, peak memory {peak} MiB{gpu}")


if __name__ == "__main__":
    main()
