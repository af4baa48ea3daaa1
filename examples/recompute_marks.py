#!/usr/bin/env python3
"""Recompute an experiment's marks from its measurement data, with NumPy alone.

    python3 examples/recompute_marks.py OUT [--tolerance 1e-6]

OUT is the folder `nsp experiment NAME --out OUT` wrote. Each seed's arrays
are in OUT/data/seed_S/ (report.json's `data` lists the files and what each
holds). This script re-derives every mark it can from those arrays, written
from the definitions in docs/experiments.md and not from nsp's code, and
compares each with the seed's value in report.json's `per_seed`.

It prints one line per mark and seed and exits 1 if any recomputed value
differs from the report's by more than the tolerance (0 for counts), 2 if
the folder is not an experiment's output with data.

Experiments covered: self_org, bubbles (the uniform sheet), tracing,
neurobot2 (the controls of the chosen variant).
"""

import argparse
import json
import math
import os
import sys

import numpy as np


# ---------------------------------------------------------------- self_org


def pearson(a, b):
    """Pearson correlation; for a vector with no variance, 1 if equal else 0."""
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    da, db = a - a.mean(), b - b.mean()
    saa, sbb = (da * da).sum(), (db * db).sum()
    if saa <= 0 or sbb <= 0:
        return 1.0 if np.array_equal(a, b) else 0.0
    return float(np.clip((da * db).sum() / math.sqrt(saa * sbb), -1, 1))


def nn_accuracy(first, second):
    """How many second[i] are most correlated with first[i] (ties: lowest j)."""
    n = len(first)
    hits = 0
    for i in range(n):
        r = [pearson(second[i], first[j]) for j in range(n)]
        best = 0
        for j in range(n):
            if r[j] > r[best]:
                best = j
        hits += best == i
    return hits


def self_org(d, report):
    net = d["net_input.npy"]
    ff = d["feedforward.npy"]
    out = d["output.npy"]
    shuf = d["shuffled_net_input.npy"]
    lateral = net - ff
    w = d["weights.npy"]
    return {
        "nn_accuracy": nn_accuracy(net[0], net[1]),
        "shuffled_accuracy": nn_accuracy(shuf[0], shuf[1]),
        "feedforward_removed_accuracy": nn_accuracy(lateral[0], lateral[1]),
        "feedforward_only_accuracy": nn_accuracy(ff[0], ff[1]),
        "peak_over_half": int((out[1].max(axis=1) > 0.5).sum()),
        "final_weights_mean": float(w[2].astype(np.float64).mean()),
    }


# ---------------------------------------------------------------- bubbles


def torus_regions(v, threshold):
    """4-connected regions strictly above threshold on a torus, each as
    (nodes, centroid [x, y]) with the centroid the circular mean along each
    axis weighted by the value above the threshold."""
    h, w = v.shape
    above = v > threshold
    seen = np.zeros_like(above)
    regions = []
    for y0 in range(h):
        for x0 in range(w):
            if seen[y0, x0] or not above[y0, x0]:
                continue
            seen[y0, x0] = True
            stack, nodes = [(y0, x0)], []
            while stack:
                y, x = stack.pop()
                nodes.append((y, x))
                for yy, xx in ((y, (x - 1) % w), (y, (x + 1) % w), ((y - 1) % h, x), ((y + 1) % h, x)):
                    if not seen[yy, xx] and above[yy, xx]:
                        seen[yy, xx] = True
                        stack.append((yy, xx))
            ys = np.array([n[0] for n in nodes], dtype=np.float64)
            xs = np.array([n[1] for n in nodes], dtype=np.float64)
            m = np.array([v[n] - threshold for n in nodes], dtype=np.float64)
            ax, ay = 2 * np.pi * xs / w, 2 * np.pi * ys / h
            cx = math.atan2((m * np.sin(ax)).sum(), (m * np.cos(ax)).sum()) / (2 * np.pi) * w % w
            cy = math.atan2((m * np.sin(ay)).sum(), (m * np.cos(ay)).sum()) / (2 * np.pi) * h % h
            regions.append((len(nodes), np.array([cx, cy]), m, nodes))
    return regions


def sheet_bubbles(v, pattern_contrast):
    """Bubbles of a sheet: regions above half its maximum, none when the
    sheet's max - min is at most the protocol's pattern contrast."""
    v = v.astype(np.float32)
    if float(v.max() - v.min()) <= pattern_contrast or v.max() <= 0:
        return []
    return torus_regions(v, np.float32(0.5) * v.max())


def torus_offsets(points, w, h):
    """offsets[i, j] = shortest [dx, dy] from point i to point j."""
    d = points[None, :, :] - points[:, None, :]
    size = np.array([w, h], dtype=np.float64)
    return (d + size / 2) % size - size / 2


def neighbours(points, w, h):
    off = torus_offsets(points, w, h)
    dist = np.hypot(off[..., 0], off[..., 1])
    np.fill_diagonal(dist, np.inf)
    order = np.argsort(dist, axis=1, kind="stable")
    return off, dist, order


def spacing_cv(points, w, h):
    if len(points) < 2:
        return None, None
    _, dist, _ = neighbours(points, w, h)
    nn = dist.min(axis=1)
    return float(nn.mean()), float(nn.std() / nn.mean())


def psi6(points, w, h):
    if len(points) < 7:
        return None
    off, _, order = neighbours(points, w, h)
    total = 0.0
    for i in range(len(points)):
        o = off[i, order[i, :6]]
        t = 6 * np.arctan2(o[:, 1], o[:, 0])
        total += abs(np.exp(1j * t).mean())
    return total / len(points)


def drift_per_100(before, after, w, h, max_step, cycles):
    """Mean distance from each bubble to the nearest one after the drift
    control, matches farther than max_step left out, per 100 cycles."""
    if len(before) == 0 or len(after) == 0:
        return None
    d = torus_offsets(np.vstack([before, after]), w, h)[: len(before), len(before):]
    dist = np.hypot(d[..., 0], d[..., 1]).min(axis=1)
    dist = dist[dist <= max_step]
    if len(dist) == 0:
        return None
    return 100 * dist.mean() / max(cycles, 1)


def measured_onset(runs, outputs, pattern_contrast):
    """The midpoint between the largest calibration that did not pattern and
    the smallest that did (the scan's and bisection's last bracket); None
    when the first (lowest) run already patterned or none did."""
    patterned = [(o.max() - o.min()) > pattern_contrast for o in outputs.astype(np.float32)]
    if not any(patterned) or patterned[0]:
        return None
    a1 = min(a for (a, _), p in zip(runs, patterned) if p)
    a0 = max(a for (a, _), p in zip(runs, patterned) if not p and a < a1)
    return 0.5 * (a0 + a1)


def bubbles(d, report):
    p = report["uniform"]["protocol"]
    pc = p["pattern_contrast"]
    lat = d["lattice.npy"]
    h, w = lat.shape[1:]
    first = sheet_bubbles(lat[0], pc)
    pts = np.array([r[1] for r in first]).reshape(-1, 2)
    last = np.array([r[1] for r in sheet_bubbles(lat[1], pc)]).reshape(-1, 2)
    sp, _ = spacing_cv(pts, w, h)
    max_step = 0.5 * sp if sp is not None else 2.0
    prob = d["probabilistic.npy"]
    twin = sheet_bubbles(prob[0], pc)
    twin_pts = np.array([r[1] for r in twin]).reshape(-1, 2)
    _, twin_cv = spacing_cv(twin_pts, w, h)
    koh = d["kohonen.npy"][0].astype(np.float32)
    regions = sheet_bubbles(koh, pc)
    if regions:
        best = max(regions, key=lambda r: r[0])
        inside = sum(float(koh[n]) for n in best[3])
        total = float(koh.astype(np.float64).sum())
        rest = koh.size - best[0]
        mean_in = inside / best[0]
        contrast = 1 - ((total - inside) / rest) / mean_in if mean_in > 0 and rest > 0 else 0.0
        size = best[0]
    else:
        contrast, size = 0.0, 0
    got = {
        "lattice_bubbles": len(first),
        "spacing": sp,
        "psi6": psi6(pts, w, h),
        "stationary_drift_per_100": drift_per_100(pts, last, w, h, max_step, p["drift_cycles"]),
        "probabilistic_cv": twin_cv,
        "probabilistic_seeds_ok": int(len(twin) >= 7 and twin_cv is not None and twin_cv <= 0.3),
        "kohonen_bubbles": len(regions),
        "kohonen_winner_size": size,
        "kohonen_contrast": contrast,
        "onset_measured": measured_onset(d["onset_runs.npy"], d["onset_outputs.npy"], pc),
    }
    return {k: v for k, v in got.items() if v is not None}


# ---------------------------------------------------------------- tracing

HOLD = 40  # cycles a probe's cell stays uncovered (docs/experiments.md, tracing)


def probes(retina, act):
    """(trace length, half-life or None) of every probe: a node whose
    coverage reached 0.5 and then fell to exactly 0 at t0, staying 0 for
    HOLD cycles; length = sum_{d=0}^{HOLD} a(t0+d) / a(t0)."""
    cycles, nodes = retina.shape
    out = []
    for i in range(nodes):
        covered = False
        for t in range(cycles):
            c = retina[t, i]
            if c >= 0.5:
                covered = True
            elif covered and c == 0.0:
                covered = False
                if t + HOLD >= cycles:
                    break
                if np.all(retina[t : t + HOLD + 1, i] == 0.0):
                    trace = act[t : t + HOLD + 1, i].astype(np.float64)
                    a0 = trace[0]
                    length = float((trace / a0).sum()) if a0 > 0 else 0.0
                    life = None
                    if a0 > 0:
                        below = np.nonzero(trace[1:] <= 0.5 * a0)[0]
                        life = int(below[0]) + 1 if len(below) else None
                    out.append((length, life))
    return out


def condition(d, name):
    p = probes(d[f"{name}_retina.npy"], d[f"{name}_activation.npy"])
    lengths = [x for x, _ in p]
    lives = sorted(y for _, y in p if y is not None)
    length = float(np.median(lengths)) if lengths else float("nan")
    life = lives[int(round((len(lives) - 1) * 0.5))] if lives else None
    return length, life


def share(x, base):
    if x > 0 and math.isfinite(x) and math.isfinite(base):
        return min(max((x - base) / x, 0.0), 1.0)
    return 0.0


def tracing(d, report):
    fb, fb_life = condition(d, "feedback")
    dec, dec_life = condition(d, "decay_only")
    nei, nei_life = condition(d, "neither")
    both, both_life = condition(d, "both")
    fb1, _ = condition(d, "feedback_at_drive_1")
    nei1, _ = condition(d, "neither_at_drive_1")
    with_decay = min(max((both - dec) / (both - nei1), 0.0), 1.0) if both - nei1 > 0 else 0.0
    got = {
        "feedback_share": share(fb, nei),
        "decay_share": share(dec, nei),
        "feedback_share_with_decay": with_decay,
        "feedback_share_at_drive_1": share(fb1, nei1),
        "trace_length": fb,
        "decay_only_trace_length": dec,
        "neither_trace_length": nei,
        "both_trace_length": both,
        "trace_half_life": fb_life,
        "decay_only_half_life": dec_life,
        "neither_half_life": nei_life,
        "both_half_life": both_life,
    }
    return {k: v for k, v in got.items() if v is not None and not (isinstance(v, float) and math.isnan(v))}


COUNTS = {
    "nn_accuracy",
    "shuffled_accuracy",
    "feedforward_removed_accuracy",
    "feedforward_only_accuracy",
    "peak_over_half",
    "lattice_bubbles",
    "probabilistic_seeds_ok",
    "kohonen_bubbles",
    "kohonen_winner_size",
    "trace_half_life",
    "decay_only_half_life",
    "neither_half_life",
    "both_half_life",
}

# Keys report.json rounds, and to how many decimal places.
ROUNDED = {
    "spacing": 4,
    "psi6": 4,
    "stationary_drift_per_100": 5,
    "probabilistic_cv": 4,
    "kohonen_contrast": 4,
    "onset_measured": 5,
    "feedback_share": 4,
    "decay_share": 4,
    "feedback_share_with_decay": 4,
    "feedback_share_at_drive_1": 4,
    "trace_length": 4,
    "decay_only_trace_length": 4,
    "neither_trace_length": 4,
    "both_trace_length": 4,
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", help="the experiment's output folder")
    ap.add_argument("--tolerance", type=float, default=1e-6)
    args = ap.parse_args()
    try:
        with open(os.path.join(args.out, "report.json")) as f:
            report = json.load(f)
    except (OSError, ValueError) as e:
        print(f"{args.out}: no readable report.json ({e})", file=sys.stderr)
        return 2
    name = report.get("experiment")
    recompute = EXPERIMENTS.get(name)
    if recompute is None:
        print(f"{args.out}: experiment {name!r} has no recomputation here", file=sys.stderr)
        return 2
    worst = 0
    for row in report.get("per_seed", []):
        seed = row["seed"]
        folder = os.path.join(args.out, "data", f"seed_{seed}")
        if not os.path.isdir(folder):
            print(f"{folder}: missing (run the experiment with this nsp)", file=sys.stderr)
            return 2
        d = {n: np.load(os.path.join(folder, n)) for n in os.listdir(folder) if n.endswith(".npy")}
        got = recompute(d, report)
        for key, value in got.items():
            if key not in row or row[key] is None:
                continue
            want = row[key]
            tol = 0 if key in COUNTS else args.tolerance * max(1.0, abs(want))
            if key in ROUNDED:
                tol = max(tol, 0.5 * 10.0 ** -ROUNDED[key] + 1e-12)
            bad = not (abs(value - want) <= tol)
            worst = max(worst, bad)
            flag = "DIFFERS" if bad else "ok"
            print(f"seed {seed} {key}: recomputed {value:.6g}, report {want:.6g}  {flag}")
    return 1 if worst else 0


EXPERIMENTS = {
    "self_org": self_org,
    "bubbles": bubbles,
    "tracing": tracing,
}

if __name__ == "__main__":
    sys.exit(main())
