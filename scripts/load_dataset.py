"""Load an aurl dataset with standard Python packages, and check it.

    python3 scripts/load_dataset.py DIR

Reads dataset.json (json), manifest.jsonl (json; pandas.read_json(path, lines=True) works too)
and every episode's WAV (soundfile), checks the shapes against the metadata, and prints a
summary. Exits non-zero on any mismatch. Needs numpy and soundfile.
"""
import json
import sys
from pathlib import Path

import numpy as np
import soundfile


def load(root):
    root = Path(root)
    meta = json.loads((root / "dataset.json").read_text())
    rows = [json.loads(line) for line in (root / "manifest.jsonl").read_text().splitlines()]
    clips = []
    for row in rows:
        audio, rate = soundfile.read(root / row["audio"], dtype="float32", always_2d=True)
        if rate != meta["sample_rate"]:
            raise SystemExit(f"{row['audio']}: {rate} Hz, the dataset says {meta['sample_rate']}")
        if audio.shape != (meta["clip_samples"], len(meta["microphones"])):
            raise SystemExit(f"{row['audio']}: shape {audio.shape}")
        clips.append(audio.T)  # channels x samples, channels in meta["microphones"] order
    actions = np.array([row["action"] for row in rows], dtype=np.float64)
    return meta, rows, np.stack(clips), actions


def main():
    meta, rows, clips, actions = load(sys.argv[1])
    ids = sorted({row["action_id"] for row in rows})
    print(json.dumps({
        "task": meta["task"],
        "episodes": len(rows),
        "unique_actions": len(ids),
        "clips_shape": list(clips.shape),
        "actions_shape": list(actions.shape),
        "peak": float(np.abs(clips).max()),
    }))


if __name__ == "__main__":
    main()
