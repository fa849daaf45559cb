"""The features of a dataset computed by torchaudio and by librosa, timed, for the comparison
with `aurl features` in BENCHMARKS.md.

    python3 benches/features_reference.py DIR PRESET [EPISODES]

Does what `aurl features DIR --preset PRESET` does for the first EPISODES episodes of the
manifest (default all): read each WAV (soundfile), clip or zero-pad it to the preset's length,
resample 44.1 -> 11 kHz, mel spectrogram (n_fft 400, hop 160 or 200, 16 HTK bands, power 2,
centred with reflect padding; for reference-code the window-normalised STFT and the filterbank
built for 44.1 kHz). torchaudio: Resample + MelSpectrogram on float32 tensors, on as many
threads as torch takes. librosa: librosa.resample (soxr, its default) + melspectrogram.
Prints episodes per second for each. Needs torch, torchaudio, librosa, soundfile. The
reference-code clip length of each task comes from `aurl tasks --json` (the binary in $AURL,
default target/release/aurl), so that it is stated once, in the task's definition.
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
import soundfile
import torch
import torchaudio
import librosa



def reference_clip_samples(task):
    aurl = os.environ.get("AURL", "target/release/aurl")
    tasks = json.loads(subprocess.run([aurl, "tasks", "--json"], check=True,
                                      capture_output=True, text=True).stdout)
    return next(t["reference_clip_samples"] for t in tasks if t["name"] == task)


def main():
    root, preset = sys.argv[1], sys.argv[2]
    meta = json.load(open(f"{root}/dataset.json"))
    rows = [json.loads(l) for l in open(f"{root}/manifest.jsonl")]
    if len(sys.argv) > 3:
        rows = rows[: int(sys.argv[3])]
    if preset == "paper":
        clip, hop, fb_rate, normalized = 4 * 44100, 160, 11000, False
    else:
        clip, hop, fb_rate, normalized = reference_clip_samples(meta["task"]), 200, 44100, True

    def load(row):
        audio, _ = soundfile.read(f"{root}/{row['audio']}", dtype="float32", always_2d=True)
        x = np.zeros((audio.shape[1], clip), np.float32)
        n = min(clip, audio.shape[0])
        x[:, :n] = audio[:n].T
        return x

    resample = torchaudio.transforms.Resample(44100, 11000)
    mel = torchaudio.transforms.MelSpectrogram(sample_rate=fb_rate, n_fft=400, win_length=400,
                                               hop_length=hop, n_mels=16, normalized=normalized)
    start = time.perf_counter()
    shape = None
    with torch.inference_mode():
        for row in rows:
            shape = mel(resample(torch.from_numpy(load(row)))).shape
    t_torch = time.perf_counter() - start

    fb = librosa.filters.mel(sr=fb_rate, n_fft=400, n_mels=16, htk=True, norm=None)
    window_norm = np.sqrt((librosa.filters.get_window("hann", 400) ** 2).sum())
    start = time.perf_counter()
    for row in rows:
        y = librosa.resample(load(row), orig_sr=44100, target_sr=11000)
        s = np.abs(librosa.stft(y, n_fft=400, hop_length=hop, center=True, pad_mode="reflect")) ** 2
        if normalized:
            s /= window_norm ** 2
        m = np.einsum("mf,cft->cmt", fb, s)
    t_librosa = time.perf_counter() - start
    n = len(rows)
    print(json.dumps({
        "episodes": n, "shape": list(shape), "torch_threads": torch.get_num_threads(),
        "torchaudio_s": round(t_torch, 2), "torchaudio_per_s": round(n / t_torch, 1),
        "librosa_s": round(t_librosa, 2), "librosa_per_s": round(n / t_librosa, 1),
        "librosa_shape": list(m.shape),
    }))


if __name__ == "__main__":
    main()
