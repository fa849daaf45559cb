#!/usr/bin/env python3
"""Recomputes a protocol run's Tables 1 and 2 from the files they name, with numpy and none of
aurl's code, and compares them with the tables aurl wrote.

    python3 scripts/check_tables.py RUN

RUN is the directory of `aurl reproduce` or `aurl demo`. `RUN/tables/entries.json` lists, per
table, each (task, method, seed) and its file: a `predictions.csv` (Table 1: the squared error
of the normalised actions summed over dimensions, averaged over the test episodes) or a
`rollouts.csv` (Table 2: the mean normalised distance of one method's rollouts). Each cell is
the mean over seeds and the sample standard deviation (ddof 1, none for one seed). Prints one
JSON line per table with the cells compared and the largest difference; exits 1 if any cell
differs by more than 1e-9 (relative), or is missing.
"""

import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np


def table_1_figure(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    truth = np.array([[float(r[k]) for k in r if k.startswith("true_normalised_")] for r in rows])
    pred = np.array([[float(r[k]) for k in r if k.startswith("predicted_normalised_")] for r in rows])
    return float(np.mean(np.sum((truth - pred) ** 2, axis=1)))


def table_2_figure(path, method):
    with open(path, newline="") as f:
        values = [float(r["normalised"]) for r in csv.DictReader(f) if r["method"] == method]
    return float(np.mean(values))


def written(path):
    cells = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            if r["source"] == "simulation":
                std = float(r["std"]) if r["std"] else None
                cells[(r["method"], r["task"])] = (float(r["mean"]), std)
    return cells


def main():
    run = Path(sys.argv[1])
    entries = json.loads((run / "tables" / "entries.json").read_text())
    ok = True
    for name in ["table_1", "table_2"]:
        per_seed = defaultdict(list)
        for e in entries[name]:
            if name == "table_1":
                v = table_1_figure(e["file"])
            else:
                v = table_2_figure(e["file"], e.get("rollout_method") or e["method"])
            per_seed[(e["method"], e["task"])].append(v)
        theirs = written(run / "tables" / (name.replace("_", "-") + ".csv"))
        worst = 0.0
        for key, values in per_seed.items():
            values = np.array(values)
            mean = float(values.mean())
            std = float(values.std(ddof=1)) if len(values) > 1 else None
            if key not in theirs:
                print(f"{name}: {key} missing from the written table", file=sys.stderr)
                ok = False
                continue
            their_mean, their_std = theirs[key]
            for a, b in [(mean, their_mean), (std, their_std)]:
                if (a is None) != (b is None):
                    ok = False
                    continue
                if a is not None:
                    d = abs(a - b) / max(1.0, abs(a))
                    worst = max(worst, d)
                    ok = ok and d <= 1e-9
        if set(theirs) != set(per_seed):
            ok = False
        print(json.dumps({"table": name, "cells": len(per_seed), "largest_difference": worst}))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
