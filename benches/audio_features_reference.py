"""transformers' data2vec-audio-base features of 4 s clips, for `benches/audio_features.rs`.

    python3 benches/audio_features_reference.py

Needs torch and transformers. Times what the bench times (the mean-pooled last hidden state,
inference, 1 and 4 clips of 64 000 samples) at one thread and at two, each the mean of five
runs after a warm-up, and prints clips a second.
"""
import time

import torch
import transformers
from transformers import Data2VecAudioConfig, Data2VecAudioModel


def main():
    model = Data2VecAudioModel(Data2VecAudioConfig()).eval()
    print(f"torch {torch.__version__}, transformers {transformers.__version__}")
    for threads in (1, 2):
        torch.set_num_threads(threads)
        for clips in (1, 4):
            x = torch.randn(clips, 64_000)
            with torch.no_grad():
                model(x)
                start = time.perf_counter()
                for _ in range(5):
                    model(x).last_hidden_state.mean(dim=1)
                per_run = (time.perf_counter() - start) / 5
            print(f"{threads} thread(s), {clips} clips: {per_run * 1000:.0f} ms, "
                  f"{clips / per_run:.2f} clips/s")


if __name__ == "__main__":
    main()
