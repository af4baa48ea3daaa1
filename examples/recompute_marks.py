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
import re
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


def self_org_consistency(d):
    """The controls' construction, checked from the data: the feed-forward
    part is w_k sum_j c_ij (o_j - theta_E) [o_j > theta_E] of the clamped
    image with the compared epoch-set's weights, and the shuffled control's
    weights are each row of the trained weights permuted."""
    images, w, ff = d["images.npy"], d["weights.npy"], d["feedforward.npy"]
    tw = d["test_weights.npy"]
    row_ptr, cols, theta = d["row_ptr.npy"], d["columns.npy"], d["threshold.npy"][0]
    scale = d["scale.npy"]
    rows = len(row_ptr) - 1
    node = np.repeat(np.arange(rows), np.diff(row_ptr))
    worst = 0.0
    for k in range(2):
        for i, img in enumerate(images):
            o = img[cols]
            drive = np.where(o > theta, tw[k, i].astype(np.float64) * (o - theta).astype(np.float64), 0.0)
            part = (scale[k, i] * np.bincount(node, weights=drive, minlength=rows)).astype(np.float32)
            worst = max(worst, float(np.abs(part - ff[k, i]).max() / max(1e-12, np.abs(ff[k, i]).max())))
    shuffled = d["shuffled_weights.npy"]
    permuted = all(
        np.array_equal(np.sort(shuffled[k, a:b]), np.sort(w[k + 1, a:b]))
        for k in range(2)
        for a, b in zip(row_ptr[:-1], row_ptr[1:])
    )
    moved = float((shuffled != w[1:]).mean())
    return [
        ("feedforward part recomputed from image, weights and scale (max relative error)", worst, worst <= 1e-5),
        ("shuffled weights are a permutation of each trained row", permuted, permuted),
        ("shuffled weights moved from their trained place (share of links)", moved, moved > 0.5),
    ]


def self_org(d, report, row):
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


def bubbles(d, report, row):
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
    # The torus' lattice is predicted from the kernel, not a stage: the
    # seed's own prediction, with the spacing recomputed here. Without a
    # usable prediction the error is undefined here (DIFFERS if the report
    # gives one).
    if "spacing_torus_relative_error" in row:
        torus = row.get("spacing_torus_predicted")
        # Numbers are finite here: the report was read with finite_float.
        usable = isinstance(torus, (int, float)) and not isinstance(torus, bool) and torus > 0
        ok = usable and sp is not None
        got["spacing_torus_relative_error"] = sp / float(torus) - 1 if ok else None
    return got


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
    retina = d.get(f"{name}_retina.npy", d.get("retina.npy"))
    p = probes(retina, d[f"{name}_activation.npy"])
    lengths = [x for x, _ in p]
    lives = sorted(y for _, y in p if y is not None)
    length = float(np.median(lengths)) if lengths else float("nan")
    # The middle one, (n - 1) / 2 rounded half up (not Python's half-even).
    life = lives[int(math.floor((len(lives) - 1) * 0.5 + 0.5))] if lives else None
    return length, life


def share(x, base):
    if x > 0 and math.isfinite(x) and math.isfinite(base):
        return min(max((x - base) / x, 0.0), 1.0)
    return 0.0


def tracing(d, report, row):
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
    # No probes: no trace length (the report's null).
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in got.items()}


# ---------------------------------------------------------------- neurobot2

FOLDS, RIDGE, GAP, MIN_SD = 5, 1e-2, 100, 1e-3  # the readout (docs/experiments.md)


def unexplained_by_period(signals, cycles, period):
    """Share of the pooled variance of the signals (one column per node)
    that a least-squares fit on [1, sin, cos] of the period's phase leaves."""
    if len(cycles) == 0:
        return 1.0  # nothing varies: nothing for the reference to explain
    ph = 2 * np.pi * (cycles % period) / period
    basis = np.stack([np.ones_like(ph), np.sin(ph), np.cos(ph)], axis=1)
    sse = sst = 0.0
    for k in range(signals.shape[1]):
        y = signals[:, k]
        tot = float(((y - y.mean()) ** 2).sum())
        w = np.linalg.lstsq(basis, y, rcond=None)[0]
        sse += min(float(((y - basis @ w) ** 2).sum()), tot)
        sst += tot
    return min(max(sse / sst, 0.0), 1.0) if sst > 0 else 1.0


def readout_r2(x, angles):
    """Mean over joints of the out-of-fold R^2 of a ridge readout: FOLDS
    contiguous folds, each fitted on the samples more than GAP away,
    features standardised on the training samples (population sd; those
    below MIN_SD left out), penalty RIDGE per training sample, SST about the
    mean of all samples."""
    n = len(x)
    r2 = []
    for j in range(angles.shape[1]):
        y = angles[:, j]
        ym_all = y.mean()
        sse = sst = 0.0
        for f in range(FOLDS):
            lo, hi = f * n // FOLDS, (f + 1) * n // FOLDS
            i = np.arange(n)
            train = i[(i + GAP < lo) | (i >= hi + GAP)]
            xt = x[train]
            mu = xt.mean(axis=0)
            sd = np.sqrt(((xt - mu) ** 2).mean(axis=0))
            keep = sd >= MIN_SD
            z = (xt[:, keep] - mu[keep]) / sd[keep]
            ym = y[train].mean()
            a = z.T @ z + RIDGE * len(train) * np.eye(keep.sum())
            w = np.linalg.solve(a, z.T @ (y[train] - ym))
            pred = ym + ((x[lo:hi, keep] - mu[keep]) / sd[keep]) @ w
            sse += float(((y[lo:hi] - pred) ** 2).sum())
            sst += float(((y[lo:hi] - ym_all) ** 2).sum())
        r2.append(1 - sse / sst if sst > 0 else 0.0)
    return float(np.mean(r2))


def control_arm(d, p):
    """One control arm's marks from its files (prefix p)."""
    cycles = d[f"{p}cycles.npy"]
    sender = d[f"{p}sender.npy"].astype(np.float64)
    angles = d[f"{p}angles.npy"].astype(np.float64)
    (on_lo, on_hi), (off_lo, off_hi), (cut_lo, cut_hi) = d[f"{p}windows.npy"]
    train = on_hi
    period = float(d[f"{p}period.npy"][0]) if f"{p}period.npy" in d else float(off_lo - on_hi)

    def window(lo, hi):
        return (cycles >= lo) & (cycles < hi)

    def motion(m):
        if not m.any():
            return 0.0, 0.0
        sd = sender[m].std(axis=0).mean()
        rng = (angles[m].max(axis=0) - angles[m].min(axis=0)).max()
        return float(sd), float(max(rng, 0.0))

    on, off, cut = window(on_lo, on_hi), window(off_lo, off_hi), window(cut_lo, cut_hi)
    sd_on, range_on = motion(on)
    sd_off, range_off = motion(off)
    sd_cut, range_cut = motion(cut)
    start = int(d[f"{p}readout_start.npy"][0])
    x = d[f"{p}readout_visual.npy"].astype(np.float64)
    read_angles = angles[start : start + len(x)]
    order = d[f"{p}readout_shuffled_order.npy"]
    r2 = readout_r2(x, read_angles)
    r2_shuffled = readout_r2(x, read_angles[order])
    w = d[f"{p}r2vc_weights.npy"]
    if len(x) and int(cycles[start + len(x) - 1]) >= train:
        raise Unusable(f"{p}readout_start.npy: the readout samples reach past training")
    return {
        "oscillator_off_unexplained": unexplained_by_period(sender[off], cycles[off], period),
        "oscillator_on_unexplained": unexplained_by_period(sender[on], cycles[on], period),
        "sender_sd_oscillator_on": sd_on,
        "sender_sd_oscillator_off": sd_off,
        "sender_sd_vc2mc_cut": sd_cut,
        "angle_range_oscillator_on": range_on,
        "angle_range_oscillator_off": range_off,
        "angle_range_vc2mc_cut": range_cut,
        "moves_under_visual_control": int(sd_off >= 0.5 * sd_on and range_off >= 2 * range_cut and range_off > 0),
        "readout_r2": min(max(r2, 0.0), 1.0),
        "readout_r2_raw": r2,
        "readout_r2_shuffled": min(max(r2_shuffled, 0.0), 1.0),
        "weights_above_095_at_20k": float((w[1] > np.float32(0.95)).mean()),
        "mean_weight_final": float(w[1].astype(np.float64).mean()),
    }


def area_order(report):
    """The rows of area_means.npy by area name: report.json's `area_order`
    (the model's areas in its order); a report without it (older nsp) by
    the description in data.files ("area (retina, visual (neural), ...) x
    cycle ..."). Where both are there they must agree."""
    text = ((report.get("data") or {}).get("files") or {}).get("area_means.npy", "")
    m = re.search(r"area \((.*)\) x cycle", text)
    described = [n.replace(" (neural)", "").strip() for n in m.group(1).split(", ")] if m else None
    if "area_order" not in report:
        names = described
    else:
        names = report["area_order"]
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise Unusable("report.json's area_order is not a list of area names")
        if described is not None and described != names:
            raise Unusable("report.json's area_order and area_means.npy's description differ")
    if names is None:
        raise Unusable("report.json does not say which area each row of area_means.npy is")
    if len(set(names)) != len(names):
        raise Unusable("report.json names an area of area_means.npy twice")
    missing = {"visual", "motor", "sender"} - set(names)
    if missing:
        raise Unusable(f"area_means.npy has no row for {sorted(missing)}")
    return {n: i for i, n in enumerate(names)}


def neurobot2(d, report, row):
    got = {}
    for p in ("", "no_learning_", "built_in_rule_"):
        got.update({p + k: v for k, v in control_arm(d, p).items()})
    means = d["area_means.npy"]
    if means.ndim != 2 or means.shape[1] == 0:
        raise Unusable("area_means.npy is not areas x cycles")
    at = area_order(report)
    rows = [at["visual"], at["motor"], at["sender"]]
    if means.shape[0] != len(at):
        raise Unusable("area_means.npy's rows are not the areas report.json names")
    neural = means[rows]
    got["areas_visual_mean"] = float(means[at["visual"]].mean())
    got["areas_motor_mean"] = float(means[at["motor"]].mean())
    got["areas_sender_mean"] = float(means[at["sender"]].mean())
    # The report's own limits of a saturated and a dead area's mean output.
    high, low = float(report["saturated_above"]), float(report["dead_below"])
    got["fraction_saturated"] = float((neural > high).any(axis=0).mean())
    got["fraction_dead"] = float((neural < low).any(axis=0).mean())
    if "calibration_area_means.npy" in d:
        study = d["calibration_area_means.npy"]
        runs = len(report.get("per_calibration") or [])
        if study.ndim != 4 or study.shape[:3] != (2, runs, len(at)) or study.shape[3] == 0:
            raise Unusable(
                "calibration_area_means.npy is not [homeostatic, thesis] x calibration x area x cycle"
                " for the calibrations and areas report.json names"
            )
        got.update(calibration_study(study, high, low, rows))
    elif "per_calibration" in report:
        raise Unusable("report.json has a calibration study but its data lists no calibration_area_means.npy")
    return got


def calibration_study(means, high, low, rows):
    """--calibration homeostatic: each calibration's run scored on its
    second half; `rows` are the visual, motor and sender areas' rows (the
    model's areas, as in area_means.npy)."""
    got = {}
    for m, group in enumerate(("per_calibration", "per_calibration_control")):
        working = 0
        for k, run in enumerate(means[m]):
            second = run[:, run.shape[1] // 2 :]
            v, mo, se = (float(second[a].mean()) for a in rows)
            sat = float((second[rows] > high).any(axis=0).mean())
            dead = float((second[rows] < low).any(axis=0).mean())
            ok = 0.1 <= v <= 0.5 and 0.1 <= mo <= 0.5 and sat == 0 and dead == 0
            working += ok
            for key, value in (
                ("visual_mean_output", v),
                ("motor_mean_output", mo),
                ("sender_mean_output", se),
                ("fraction_saturated", sat),
                ("fraction_dead", dead),
                ("working", int(ok)),
            ):
                got[f"{group}_{k}_{key}"] = value
        got["calibrations_working" if m == 0 else "control_calibrations_working"] = working
    return got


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
    "moves_under_visual_control",
    "no_learning_moves_under_visual_control",
    "built_in_rule_moves_under_visual_control",
    "calibrations_working",
    "control_calibrations_working",
}

# Keys report.json rounds, and to how many decimal places.
ROUNDED = {
    "spacing": 4,
    "spacing_torus_relative_error": 4,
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


def flatten(report, prefix=""):
    """The report's numbers and booleans with nested keys joined by "_"
    (for the first seed, whose non-mark keys the report holds)."""
    out = {}
    for k, v in report.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}_"))
        elif v is None or isinstance(v, (bool, int, float)):
            out.setdefault(f"{prefix}{k}", v)
    return out


class Unusable(Exception):
    """The folder's report or data cannot be recomputed from (exit 2)."""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", help="the experiment's output folder")
    ap.add_argument("--tolerance", type=float, default=1e-6)
    args = ap.parse_args()
    try:
        return compare(args)
    except OverflowError as e:
        print(f"{args.out}: a number in report.json is out of range ({e})", file=sys.stderr)
        return 2
    except Unusable as e:
        print(f"{args.out}: {e}", file=sys.stderr)
        return 2
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError, EOFError, MemoryError, RecursionError) as e:
        print(f"{args.out}: cannot recompute from this data ({type(e).__name__}: {e})", file=sys.stderr)
        return 2


def described_shape(text):
    """The shape report.json's data.files gives a file ("<f4 [200, 1024]:
    ..."), or None where the description gives none."""
    m = re.match(r"\S+ \[([0-9, ]*)\]", text) if isinstance(text, str) else None
    if m is None:
        return None
    return tuple(int(n) for n in m.group(1).replace(" ", "").split(",") if n)


def load_seed(folder, names, first):
    """The arrays named in report.json's data.files from one seed's folder,
    each with as many axes as its description gives (and, for the `first`
    seed, whose files the report describes, that very shape)."""
    if not os.path.isdir(folder):
        raise Unusable(f"{folder}: missing (run the experiment with this nsp)")
    d = {}
    for n in names:
        path = os.path.join(folder, n)
        if not os.path.isfile(path):
            raise Unusable(f"{path}: missing")
        a = np.load(path, allow_pickle=False)
        if a.dtype.kind not in "biuf":
            raise Unusable(f"{path}: {a.dtype} is not a real number type")
        shape = described_shape(names[n])
        if shape is not None and (a.ndim != len(shape) or (first and a.shape != shape)):
            raise Unusable(f"{path}: shape {list(a.shape)}, report.json describes {list(shape)}")
        d[n] = a
    return d


def not_json(name):
    """NaN and Infinity, which Python's json reads but JSON has not (nsp
    never writes them): a damaged report, not a number to compare."""
    raise ValueError(f"{name} is not a JSON number")


def finite_float(text):
    """A JSON number as a float; one beyond a double's range (1e400, which
    Python reads as inf) is a damaged report, as NaN and Infinity are."""
    x = float(text)
    if not math.isfinite(x):
        raise ValueError(f"{text} is out of a double's range")
    return x


def compare(args):
    try:
        with open(os.path.join(args.out, "report.json")) as f:
            report = json.load(f, parse_constant=not_json, parse_float=finite_float)
    except (OSError, ValueError) as e:
        raise Unusable(f"no readable report.json ({e})")
    if not isinstance(report, dict):
        raise Unusable("report.json is not an experiment's report")
    name = report.get("experiment")
    recompute = EXPERIMENTS.get(name)
    if recompute is None:
        raise Unusable(f"experiment {name!r} has no recomputation here")
    rows = report.get("per_seed")
    names = (report.get("data") or {}).get("files")
    if not rows or not isinstance(rows, list):
        raise Unusable("report.json has no per_seed rows")
    if not names:
        raise Unusable("report.json lists no data files (an nsp before measurement data?)")
    if not isinstance(names, dict):
        raise Unusable("report.json's data.files is not an object")
    marks = report.get("marks") or []
    worst = 0
    for row in rows:
        if not isinstance(row, dict):
            raise Unusable("a per_seed row is not an object")
        lacking = [m for m in marks if m not in row]
        if lacking:
            raise Unusable(f"per_seed row of seed {row.get('seed')} lacks {', '.join(lacking[:3])}")
        seed = row["seed"]
        d = load_seed(os.path.join(args.out, "data", f"seed_{seed}"), names, seed == rows[0]["seed"])
        got = recompute(d, report, row)
        first = flatten(report) if seed == rows[0]["seed"] else {}
        for key, value in got.items():
            if key in row:
                want = row[key]
            elif key in first:
                want = first[key]
            else:
                continue  # a key the report keeps for its first seed only
            if want is None or value is None:
                # Undefined on one side only (no probes, no bubbles, ...).
                bad = (want is None) != (value is None)
                worst = max(worst, bad)
                print(f"seed {seed} {key}: recomputed {value}, report {want}  {'DIFFERS' if bad else 'ok'}")
                continue
            if not isinstance(want, (int, float)):  # a bool counts as 0 or 1
                raise Unusable(f"report.json's {key} is not a number")
            want = float(want)
            exact = key in COUNTS or key.endswith("_working")
            tol = 0 if exact else args.tolerance * max(1.0, abs(want))
            if key in ROUNDED:
                tol = max(tol, 0.5 * 10.0 ** -ROUNDED[key] + 1e-12)
            bad = not (abs(value - want) <= tol)
            worst = max(worst, bad)
            flag = "DIFFERS" if bad else "ok"
            print(f"seed {seed} {key}: recomputed {value:.6g}, report {want:.6g}  {flag}")
        for what, value, holds in CONSISTENCY.get(name, lambda _: [])(d):
            worst = max(worst, not holds)
            print(f"seed {seed} check: {what}: {value}  {'ok' if holds else 'FAILS'}")
    return 1 if worst else 0


# Checks of how the data was made (not marks): experiment -> function of
# the data giving (what, value, holds).
CONSISTENCY = {
    "self_org": self_org_consistency,
}

EXPERIMENTS = {
    "self_org": self_org,
    "bubbles": bubbles,
    "tracing": tracing,
    "neurobot2": neurobot2,
}

if __name__ == "__main__":
    sys.exit(main())
