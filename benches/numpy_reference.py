#!/usr/bin/env python3
"""A straightforward NumPy/SciPy implementation of the NSP cycle
(docs/equations.md sections 3-5): one SciPy CSR matrix-vector product per
link class, vectorised node and learning updates, all in float32: the interpreted peer
nsp's speed is measured against per cycle, on the same grown network
(docs/benchmarks.md).

It reads the network that `nsp run` grew, so both simulate the very same
links:

    nsp run MODEL --cycles 0 --no-frames --out DIR
    python3 benches/numpy_reference.py DIR --cycles 100 --warmup 10

and prints one JSON line: model, nodes, synapses, s_per_cycle. The input
areas hold the same fixed pattern `nsp bench` puts on them (a hashed
uniform in [0, 1], see src/bench.rs `bench_inputs`); the world is not
simulated (as in `nsp bench`, which times the engine's cycles).

`--check RUN` instead runs as many cycles as the recording of an
`nsp run MODEL --cycles N --record ... --out RUN` (same model and seed, no
world input: inputs stay 0) and prints the largest difference from what nsp
recorded and from its final weights. The sums run in SciPy's order, not
nsp's, so agreement is to float rounding, not bit for bit.

Needs numpy and scipy (`pip install numpy scipy`).
"""

import argparse
import json
import os
import sys
import time

import numpy as np
import scipy.sparse as sp

F = np.float32


def mix32(x):
    """The lowbias32 finaliser of src/equations.rs, on uint32 arrays."""
    x = x.astype(np.uint32)
    x ^= x >> np.uint32(16)
    x *= np.uint32(0x7FEB352D)
    x ^= x >> np.uint32(15)
    x *= np.uint32(0x846CA68B)
    x ^= x >> np.uint32(16)
    return x


def hash_uniform(h):
    return (((h >> np.uint32(8)).astype(F)) + F(0.5)) * F(1.0 / 16777216.0)


def noise_normal(seed, cycle, area, n):
    """standard_normal of src/equations.rs for nodes 0..n (float32)."""
    def u(v):
        return np.array([v & 0xFFFFFFFF], dtype=np.uint32)
    h = mix32(u(seed) ^ u(0x9E3779B9))
    h = mix32(h ^ u(seed >> 32))
    h = mix32(h ^ u(cycle))
    h = mix32(h ^ u(cycle >> 32))
    h = mix32(h ^ u(area))
    node2 = np.arange(n, dtype=np.uint32) * np.uint32(2)
    u1 = hash_uniform(mix32(h ^ node2))
    u2 = hash_uniform(mix32(h ^ (node2 + np.uint32(1))))
    return np.sqrt(F(-2.0) * np.log(u1)) * np.cos(F(2.0 * np.pi) * u2)


def sigmoid(x, theta, eps):
    return F(1.0) / (F(1.0) + np.exp((F(theta) - x) / F(eps)))


def fires(s, t):
    if t < s["start"] or s["every"] == 0:
        return False
    if s.get("end") is not None and t > s["end"]:
        return False
    return (t - s["start"]) % s["every"] == 0


class Net:
    def __init__(self, run_dir, weights="initial"):
        m = json.load(open(os.path.join(run_dir, "manifest.json")))
        self.manifest = m
        model = m["model"]
        self.name = model["name"]
        self.seed = model["seed"]
        self.areas = model["areas"]
        self.index = {a["name"]: i for i, a in enumerate(self.areas)}
        scales = {c["name"]: c["scale"] for c in m["network"]["classes"]}
        self.classes = []
        for link in model["links"]:
            for cl in link["classes"]:
                name = f'{link["name"]}.{cl["name"]}'
                z = np.load(os.path.join(run_dir, "links", weights, name + ".npz"))
                mat = sp.csr_matrix(
                    (z["data"].astype(F), z["indices"], z["indptr"]), shape=tuple(z["shape"])
                )
                c = {
                    "name": name,
                    "from": self.index[link["from"]],
                    "to": self.index[link["to"]],
                    "sign": cl["sign"],
                    "threshold": F(cl["threshold"]),
                    "scale": F(scales[name]),
                    "learn": cl.get("learn"),
                    "m": mat,
                }
                if c["learn"] is not None:
                    # The sink row of every stored link, for the learning rule.
                    c["rows"] = np.repeat(
                        np.arange(mat.shape[0], dtype=np.int32), np.diff(mat.indptr)
                    )
                self.classes.append(c)

    def nodes(self):
        return sum(a["size"][0] * a["size"][1] for a in self.areas)

    def synapses(self):
        return sum(c["m"].nnz for c in self.classes)


class Sim:
    def __init__(self, net):
        self.net = net
        self.st = []
        for a in net.areas:
            n = a["size"][0] * a["size"][1]
            p = a["neuron"]
            o0 = sigmoid(F(0.0), p["theta_output"], p["eps_output"]) if a["kind"] != "input" else F(0.0)
            self.st.append(
                {
                    "net_input": np.zeros(n, F),
                    "inhibition": np.zeros(n, F),
                    "activation": np.zeros(n, F),
                    "output": np.full(n, o0, F),
                    "depression": np.zeros(n, F),
                    "average": np.zeros(n, F),
                    "refractory": np.zeros(n, np.int64),
                }
            )

    def set_bench_inputs(self):
        for a, area in enumerate(self.net.areas):
            if area["kind"] == "input":
                n = self.st[a]["output"].size
                i = np.arange(n, dtype=np.uint32)
                self.st[a]["output"][:] = hash_uniform(mix32(i ^ mix32(np.array([a], np.uint32))))

    def step(self, t):
        net = self.net
        snap = [s["output"].copy() for s in self.st]
        upd = [a["kind"] != "input" and fires(a["schedule"], t) for a in net.areas]
        # Input of every updated area, from the snapshot (Jacobi).
        acc = {}
        for c in net.classes:
            if not upd[c["to"]]:
                continue
            o = snap[c["from"]]
            th = c["threshold"]
            pre = np.where(o > th, o - th, F(0.0))
            s = c["m"] @ pre
            key = (c["to"], c["sign"])
            acc[key] = acc.get(key, 0) + c["scale"] * s
        for a, area in enumerate(net.areas):
            if not upd[a]:
                continue
            st = self.st[a]
            p = area["neuron"]
            n = st["output"].size
            A = np.asarray(acc.get((a, "excitatory"), np.zeros(n, F)), F)
            I = np.asarray(acc.get((a, "inhibitory"), np.zeros(n, F)), F)
            gate = sigmoid(I, p["theta_inhibition"], p["eps_inhibition"])
            D = F(p["depression_growth"]) * st["activation"] + F(p["depression_decay"]) * st["depression"]
            r = st["refractory"]
            r = np.where((r == 0) & (D > F(p["depression_threshold"])), p["refractory_cycles"], r)
            refr = r > 0
            phi = np.where(refr, F(p["refractory_gain"]), F(1.0))
            r = np.where(refr, r - 1, r)
            D = np.where(refr & (r == 0), F(0.0), D)
            noise = F(0.0)
            if p["noise"]["sd"] > 0:
                noise = F(p["noise"]["mean"]) + F(p["noise"]["sd"]) * noise_normal(net.seed, t, a, n)
            s = np.maximum(A * gate * phi + F(p["decay"]) * st["activation"] + noise, F(0.0))
            lam = F(p["average_damping"])
            st["net_input"], st["inhibition"] = A, I
            st["activation"] = s.astype(F)
            st["output"] = sigmoid(s, p["theta_output"], p["eps_output"]).astype(F)
            st["depression"] = D.astype(F)
            st["average"] = (lam * s + (F(1.0) - lam) * st["average"]).astype(F)
            st["refractory"] = r
        # Learning: post = s* now, pre = the snapshot.
        for c in net.classes:
            l = c["learn"]
            if l is None or not fires(l["schedule"], t):
                continue
            m = c["m"]
            post = self.st[c["to"]]["average"][c["rows"]]
            pre = snap[c["from"]][m.indices]
            tp, tq = F(l["theta_post"]), F(l["theta_pre"])
            rule = np.asarray(l["rule"], F)
            pa, qa = pre > tq, post > tp
            R = np.where(pa, np.where(qa, rule[0], rule[1]), np.where(qa, rule[2], rule[3]))
            x = F(2.0) * m.data - F(1.0)
            y = F(1.0) - x * x
            dc = F(l["rate"]) * (y * y) * np.abs(post - tp) * np.abs(pre - tq) * R
            m.data = np.clip(m.data + dc, F(0.0), F(1.0)).astype(F)


def check(args):
    run = args.check
    rec = os.path.join(run, "record")
    cycles = np.load(os.path.join(rec, "cycles.npy"))
    net = Net(args.dir)
    sim = Sim(net)
    want = {}
    for f in os.listdir(rec):
        if f.endswith(".npy") and f != "cycles.npy":
            area, stage = f[:-4].rsplit(".", 1)
            want[(area, stage)] = np.load(os.path.join(rec, f))
    worst = 0.0
    for t in range(int(cycles[-1]) + 1):
        sim.step(t)
        hit = np.nonzero(cycles == t)[0]
        if hit.size:
            k = hit[0]
            for (area, stage), v in want.items():
                got = sim.st[net.index[area]][stage].reshape(v.shape[1:])
                worst = max(worst, float(np.max(np.abs(got.astype(np.float64) - v[k]))))
    wmax = 0.0
    for c in net.classes:
        z = np.load(os.path.join(run, "links", "final", c["name"] + ".npz"))
        wmax = max(wmax, float(np.max(np.abs(c["m"].data - z["data"]), initial=0.0)))
    print(json.dumps({"model": net.name, "cycles": int(cycles[-1]) + 1,
                      "max_state_diff": worst, "max_weight_diff": wmax}))
    ok = worst <= args.tolerance and wmax <= args.tolerance
    return 0 if ok else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="output directory of `nsp run MODEL --cycles 0 --out DIR`")
    ap.add_argument("--cycles", type=int, default=50)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--check", metavar="RUN", help="compare with a recorded nsp run instead of timing")
    ap.add_argument("--tolerance", type=float, default=1e-3)
    args = ap.parse_args()
    if args.check:
        return check(args)
    net = Net(args.dir)
    sim = Sim(net)
    sim.set_bench_inputs()
    for t in range(args.warmup):
        sim.step(t)
    t0 = time.perf_counter()
    for t in range(args.warmup, args.warmup + args.cycles):
        sim.step(t)
    s = (time.perf_counter() - t0) / args.cycles
    print(json.dumps({"model": net.name, "engine": "numpy", "nodes": net.nodes(),
                      "synapses": net.synapses(), "cycles": args.cycles, "s_per_cycle": s}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
