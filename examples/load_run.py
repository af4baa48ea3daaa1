"""Load a finished run directory (`nsp run --out DIR --record ...`) and
summarise it: the manifest, each recording's shape, the weights' change.

    nsp run --cycles 500 --record visual --out my-run
    python examples/load_run.py my-run
"""
import sys

import numpy as np

import nsp

run = nsp.load_run(sys.argv[1] if len(sys.argv) > 1 else "nsp-out")
m = run["manifest"]
print(f"{m['model']['name']}: {m['cycles']} cycles from {m['start_cycle']}, status {m['status']}, engine {m['engine']}")
for name, arr in run["record"].items():
    print(f"  {name:28s} {arr.dtype} {arr.shape}")
for cls in m["network"]["classes"]:
    try:
        w0, w1 = run["weights"](cls["name"], "initial"), run["weights"](cls["name"], "final")
    except FileNotFoundError:
        continue
    change = np.abs(w1.data - w0.data)
    print(f"  {cls['name']:12s} {cls['synapses']:7d} links, mean |change| {change.mean():.4f}")
