"""torchvision's ResNet-18 features of 224 x 224 frames, for `benches/video_features.rs`.

    python3 benches/video_features_reference.py

Needs torch and torchvision. Times what the bench times (the pooled features, inference, 5
and 40 frames a batch) at one thread and at two, each the mean of ten runs after a warm-up,
and prints frames a second.
"""
import time

import torch
import torchvision


def main():
    model = torchvision.models.resnet18().eval()
    features = torch.nn.Sequential(*list(model.children())[:-1])
    print(f"torch {torch.__version__}, torchvision {torchvision.__version__}")
    for threads in (1, 2):
        torch.set_num_threads(threads)
        for frames in (5, 40):
            x = torch.randn(frames, 3, 224, 224)
            with torch.no_grad():
                features(x)
                start = time.perf_counter()
                for _ in range(10):
                    features(x).flatten(1)
                per_run = (time.perf_counter() - start) / 10
            print(f"{threads} thread(s), {frames} frames: {per_run * 1000:.1f} ms, "
                  f"{frames / per_run:.1f} frames/s")


if __name__ == "__main__":
    main()
