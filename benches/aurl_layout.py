"""A paper-scale tree in the public AuRL layout, and the reference code's pass over it, for
timing `aurl dataset import-aurl` against PyTorch on the same files (BENCHMARKS.md).

    python3 benches/aurl_layout.py make DIR [SAMPLES]   # swatting-shaped: 3 channels, 4 s
    python3 benches/aurl_layout.py load DIR             # torch.load + torchaudio.load, timed

`make` writes SAMPLES folders (default 5000: 1000 actions x 5 repeats), each with
params.pt (torch.save of a float64 action, as the AuRL collector saved it) and
audio-clip.wav (16-bit PCM, 44.1 kHz, 3 channels, 4 s of noise bursts). `load` reads them
as the reference code's AuRLDataset does: sorted folders, torch.load of every params.pt
(grouping equal actions), then every clip read into a float tensor; it prints the seconds
taken. The reference code read clips with torchaudio.load, whose soundfile backend this calls
directly (torchaudio 2.9 and later route load through torchcodec and FFmpeg instead). Needs
torch, numpy and soundfile.
"""
import os
import sys
import time
import wave
from collections import defaultdict

import numpy as np
import torch

RATE = 44100


def make(root, samples):
    rng = np.random.default_rng(1)
    os.makedirs(root, exist_ok=True)
    frames = 4 * RATE
    for k in range(samples):
        if k % 5 == 0:
            action = np.array([rng.uniform(-0.5, 0.5), rng.uniform(1.2, 1.6), rng.uniform(2.5, 4)])
        folder = os.path.join(root, f"2022-01-01_{k // 3600:02d}-{k // 60 % 60:02d}-{k % 60:02d}_{k:06d}")
        os.makedirs(folder, exist_ok=True)
        torch.save(torch.tensor(action), os.path.join(folder, "params.pt"))
        burst = np.zeros((frames, 3))
        onset = int(rng.uniform(0.5, 1.5) * RATE)
        t = np.arange(frames - onset) / RATE
        burst[onset:] = (np.exp(-t * 8)[:, None] * rng.normal(0, 6000, (frames - onset, 3)))
        pcm = np.clip(np.round(burst + rng.normal(0, 20, (frames, 3))), -32768, 32767).astype("<i2")
        with wave.open(os.path.join(folder, "audio-clip.wav"), "wb") as w:
            w.setnchannels(3)
            w.setsampwidth(2)
            w.setframerate(RATE)
            w.writeframes(pcm.tobytes())


def load(root):
    import soundfile

    start = time.perf_counter()
    dirs = sorted(os.path.join(root, f) for f in os.listdir(root))
    actions = defaultdict(set)
    for i, d in enumerate(dirs):
        actions[tuple(torch.load(os.path.join(d, "params.pt")).float().numpy())].add(i)
    clips = 0
    for d in dirs:
        data, rate = soundfile.read(os.path.join(d, "audio-clip.wav"), dtype="float32")
        wav = torch.from_numpy(data.T)
        clips += wav[:2].shape[1] > 0
    seconds = time.perf_counter() - start
    print(f"{len(dirs)} samples, {len(actions)} actions, {clips} clips read in {seconds:.2f} s "
          f"({len(dirs) / seconds:.0f} samples/s)")


if __name__ == "__main__":
    if sys.argv[1] == "make":
        make(sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 5000)
    else:
        load(sys.argv[2])
