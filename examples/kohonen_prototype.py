"""The NumPy model behind Search 5 of docs/experiments.md (bubbles): a
Kohonen-style winner-take-all network on the uniform sheet, in the same
equations as nsp (docs/equations.md, "One neural update"), to find its
regime before any nsp run.

A 64x64 torus of visual nodes gets a uniform input 0.5 one-to-one
(priority p_ff), a Gaussian neighbourhood (range 8, sigma 2.4, weight 0.9,
priority 0.5, presynaptic threshold theta_E) and global inhibition from
every node (weight 1, threshold theta_I), with fan-in calibration a_E and
a_I; noise sd 0.002 from NumPy's generator (not nsp's counter hash), and
self-links included (nsp leaves them out). It is a guide, not a twin: the
candidates it suggests are then run in nsp (examples/bubbles_search.rs).

    python3 examples/kohonen_prototype.py "[[20], [200], [0.3], [0.3], [0.2]]" "[1, 2]" 1000

Arguments (JSON): the grid as lists of a_E, a_I, theta_I, p_ff, theta_E;
the seeds; the cycles. Prints per configuration and seed the bubbles
(regions above half the maximum, wrapped), the largest one's size, the
contrast 1 - mean(rest) / mean(winner) and the output range. Needs NumPy
and SciPy (the Brian2 virtual environment of benches/ has both). The runs
docs/experiments.md quotes are in docs/data/kohonen_prototype_runs.txt.
"""

import itertools
import json
import sys

import numpy as np
from scipy import ndimage

N = 64
THETA_O, EPS_O = 0.3, 0.1  # output sigmoid
EPS_I = -2.0  # shunting gate, theta 0
DECAY = 0.5


def gaussian_kernel(sigma, reach, weight=0.9):
    """The neighbourhood's weights c_ij as a torus kernel (self included)."""
    k = np.zeros((N, N))
    r = int(reach)
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            d2 = dx * dx + dy * dy
            if d2 <= reach * reach:
                k[dx % N, dy % N] += weight * np.exp(-d2 / (2 * sigma * sigma))
    return k


def sigmoid(x, theta, eps):
    return 1 / (1 + np.exp((theta - x) / eps))


def run(a_e, a_i, theta_i, p_ff, theta_e, cycles, seed, noise=0.002, inp=0.5):
    """The output after `cycles` cycles."""
    rng = np.random.default_rng(seed)
    kernel = np.fft.rfft2(gaussian_kernel(2.4, 8.0))
    p_e = 0.5
    # Fan-in calibration: w_k = p_k a / sum_k p_k sum_j c_ij.
    g_e = a_e / (p_ff + p_e * np.fft.irfft2(kernel, s=(N, N)).sum())
    w_ff, w_e, w_i = p_ff * g_e, p_e * g_e, a_i / (N * N)
    s = np.zeros((N, N))
    o = np.full((N, N), sigmoid(0, THETA_O, EPS_O))
    for _ in range(cycles):
        lateral = np.fft.irfft2(np.fft.rfft2(np.maximum(o - theta_e, 0)) * kernel, s=(N, N))
        a = w_ff * inp + w_e * lateral
        i = w_i * np.maximum(o - theta_i, 0).sum()
        gate = sigmoid(i, 0.0, EPS_I)
        s = np.maximum(a * gate + DECAY * s + noise * rng.standard_normal((N, N)), 0)
        o = sigmoid(s, THETA_O, EPS_O)
    return o


def torus_regions(o):
    """4-connected regions above half the maximum, joined across the edges."""
    lab, n = ndimage.label(o > 0.5 * o.max(), structure=[[0, 1, 0], [1, 1, 1], [0, 1, 0]])
    parent = list(range(n + 1))

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i in range(N):
        for a, b in ((lab[i, 0], lab[i, -1]), (lab[0, i], lab[-1, i])):
            if a and b:
                parent[root(a)] = root(b)
    lab = np.array([root(x) for x in range(n + 1)])[lab]
    return lab, [x for x in np.unique(lab) if x]


def winner(o, limit=0.25):
    """(bubbles, winner size, contrast) as nsp's `winner_of` counts them
    (of equally large regions this takes the first, nsp the last)."""
    if o.max() - o.min() <= limit:
        return 0, 0, 0.0
    lab, ids = torus_regions(o)
    sizes = {i: int((lab == i).sum()) for i in ids}
    best = max(sizes, key=sizes.get)
    if sizes[best] == o.size:
        return len(ids), sizes[best], 0.0  # no rest to contrast with
    return len(ids), sizes[best], 1 - o[lab != best].mean() / o[lab == best].mean()


def main():
    grid = json.loads(sys.argv[1])
    seeds = json.loads(sys.argv[2])
    cycles = int(sys.argv[3])
    for a_e, a_i, theta_i, p_ff, theta_e in itertools.product(*grid):
        cells = []
        for seed in seeds:
            o = run(a_e, a_i, theta_i, p_ff, theta_e, cycles, seed)
            n, size, c = winner(o)
            cells.append(f"n{n} size {size} contrast {c:.3f} [{o.min():.3f}, {o.max():.3f}]")
        print(f"a_E {a_e} a_I {a_i} theta_I {theta_i} p_ff {p_ff} theta_E {theta_e}: " + "  ".join(cells), flush=True)


if __name__ == "__main__":
    main()
