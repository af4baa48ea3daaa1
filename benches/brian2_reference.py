#!/usr/bin/env python3
"""The NSP cycle (docs/equations.md sections 3-5) in Brian2 `cpp_standalone`
with OpenMP on all cores: the compiled peer of docs/benchmarks.md, beside the NumPy
one (benches/numpy_reference.py).

It reads the network that `nsp run` grew, so both simulate the very same
links:

    nsp run MODEL --cycles 0 --no-frames --out DIR
    python benches/brian2_reference.py DIR --cycles 200 --warmup 10

and prints one JSON line. `s_per_cycle` is Brian2's own run time of the
timed cycles (`device._last_run_time`, what the generated `main` measures
around its last `Network::run`) divided by the cycle count: code
generation, compilation, process start and loading the arrays are left
out, and reported beside it (`generate_s`, `compile_s`, `process_s`: the
whole `main` process, warm-up cycles included).

One Brian2 time step is one cycle (dt = 1 ms, a formal unit). Per area a
`NeuronGroup` holds the seven stages (float32 default dtype, the
refractory counter as an integer), the per-cycle presynaptic values
`t = (o - theta) [o > theta]` per class threshold, and, for a neural area
that feeds a learning class, the start-of-phase output snapshot. Per link
class a `Synapses` object with one synapse per CSR entry, created in CSR
order (row = sink node), holds the weight and sums
`S_k,i = sum_j c_ij t_j` into its own variable of the sink group as a
Brian2 summed variable. The phase order of docs/equations.md is Brian2's
schedule inside one time step:

    start        t and the snapshot from o (every area)     run_regularly
    groups, -1   every class' S_k (summed variables)        Brian2's updater
    groups,  0   node update, steps 1-6 of section 3         run_regularly
    after_groups learning of every learning class            Synapses.run_regularly
    end          recording (--check only)                    StateMonitor

so all input sums read the outputs of the previous cycle (Jacobi), and
learning reads s* just updated and the snapshot, as nsp does. Schedules
other than "every cycle" gate the assignments with the cycle number.
Branches are a small C++ function `sel(c, a, b) = c ? a : b`, so NaN and
infinity behave as in nsp; the rectifier is `x > 0 ? x : 0` and the clamp
`min(1, max(0, x))`, as in nsp's kernels.

Brian2's summed-variable updater runs on one thread (its template has no
OpenMP loop); everything else here runs on every core. `--profile` adds
Brian2's time per code object; `--build-dir DIR` keeps the compiled
project, and `--rerun DIR` runs it again without generating or compiling
(benches/side_by_side.sh does that in its rounds).

The input areas hold the same fixed pattern `nsp bench` puts on them (a
hashed uniform in [0, 1], src/bench.rs `bench_inputs`); the world is not
simulated (as in `nsp bench`, which times the engine's cycles). Node
noise is not implemented (a model with `noise.sd > 0` is refused).

`--check RUN` instead runs as many cycles as the recording of an
`nsp run MODEL --cycles N --record ... --out RUN` (same model and seed, no
world input: inputs stay 0) and prints the largest difference from what
nsp recorded and from its final weights, whether every value is the same
bit for bit, and the first value off by more than the tolerance (cycle,
area, stage, node, and that node's stages then and a cycle before). Brian2
sums each row's links in CSR order from 0, as nsp does. `--fp` says how
the project is compiled: `strict` (the default with --check) without
`-ffast-math`, with `-ffp-contract=off` and without Brian2's loop-invariant
rewriting (`x/eps` -> `x*(1/eps)`), so that every float32 operation is
nsp's; `brian2` (the default when timing) with Brian2's default flags
(`-O3 -ffast-math -fno-finite-math-only -march=native`), which let the
compiler contract multiply-adds: agreement to float rounding, until a
threshold decides differently on a one-ulp difference (docs/benchmarks.md
says where that happens on edelman).

Needs a virtual environment with `numpy<2`, `brian2` and `scipy`, and g++:

    python3 -m venv /work/venv-brian2
    /work/venv-brian2/bin/pip install 'numpy<2' brian2 scipy
"""

import argparse
import json
import os
import shutil
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy_reference as npr  # noqa: E402  (the network loader and input hash)

F = np.float32
# Brian2 reserves `refractory`: the counter is `rcount` there.
STAGES = {"net_input": "net_input", "inhibition": "inhibition", "activation": "activation",
          "output": "output", "depression": "depression", "average": "average",
          "refractory": "rcount"}


def every_cycle(s):
    return s["start"] == 0 and s["every"] == 1 and s.get("end") is None


def fire_expr(s):
    """A Brian2 boolean expression: does schedule s fire at this time step?"""
    c = "int(t/dt + 0.5)"
    e = f"({c} >= {s['start']}) and (({c} - {s['start']}) % {s['every']} == 0)"
    if s.get("end") is not None:
        e += f" and ({c} <= {s['end']})"
    return e


def build(net, args, check_cycles=None):
    """Builds, compiles and runs the Brian2 project; returns what it measured."""
    import brian2 as b2
    from brian2 import Function, NeuronGroup, Synapses, StateMonitor, ms
    from brian2.codegen.generators.cpp_generator import CPPCodeGenerator

    b2.set_device("cpp_standalone", build_on_run=False, directory=args.build_dir)
    b2.prefs.devices.cpp_standalone.openmp_threads = args.threads
    # Brian2's default `make -j` starts every compiler at once.
    b2.prefs.devices.cpp_standalone.extra_make_args_unix = [f"-j{os.cpu_count()}"]
    b2.prefs.core.default_float_dtype = np.float32
    b2.prefs.logging.console_log_level = "WARNING"
    b2.defaultclock.dt = 1 * ms
    if args.fp == "strict":
        # No fast-math, no contracted multiply-adds, no `x/eps -> x*(1/eps)`.
        b2.prefs.codegen.cpp.extra_compile_args_gcc = [
            "-w", "-O3", "-march=native", "-ffp-contract=off", "-std=c++11"]
        b2.prefs.codegen.loop_invariant_optimisations = False

    def cpp_function(name, code, pyfunc, arg_types, return_type):
        f = Function(pyfunc, arg_units=[1] * len(arg_types), return_unit=1,
                     arg_types=arg_types, return_type=return_type)
        f.implementations.add_implementation(CPPCodeGenerator, code=code, name=name)
        return f

    # Literals in the code below are integers where nsp has 1.0 or 0.0:
    # Brian2 writes a float literal as a C++ double, which would take the
    # float32 arithmetic into double.
    sel = cpp_function(
        "nsp_sel",
        "template <typename A, typename B> static inline typename std::common_type<A, B>::type"
        " nsp_sel(const bool c, const A a, const B b) { return c ? a : b; }\n",
        lambda c, a, b: np.where(c, a, b), ["boolean", "any", "any"], "highest")
    relu = cpp_function(
        "nsp_relu",
        "static inline float nsp_relu(const float x) { return x > 0.0f ? x : 0.0f; }",
        lambda x: np.where(x > 0, x, 0), ["float"], "float")
    clamp01 = cpp_function(
        "nsp_clamp01",
        "static inline float nsp_clamp01(const float x)"
        " { return x != x ? x : (x < 0.0f ? 0.0f : (x > 1.0f ? 1.0f : x)); }",
        lambda x: np.clip(x, 0, 1), ["float"], "float")
    ns = {"sel": sel, "relu": relu, "clamp01": clamp01}

    areas = net.areas
    neural = [a["kind"] != "input" for a in areas]
    for a in areas:
        if a["kind"] != "input" and a["neuron"]["noise"]["sd"] > 0:
            raise SystemExit(f"area {a['name']}: node noise is not implemented in the Brian2 peer")
    learn_from = set(c["from"] for c in net.classes if c["learn"] is not None)
    # Per source area, the distinct thresholds its classes use.
    thresholds = [[] for _ in areas]
    for c in net.classes:
        if float(c["threshold"]) not in thresholds[c["from"]]:
            thresholds[c["from"]].append(float(c["threshold"]))

    def tname(c):
        return f"tpre{thresholds[c['from']].index(float(c['threshold']))}"

    groups = []
    objects = []
    for a, area in enumerate(areas):
        n = area["size"][0] * area["size"][1]
        eqs = ["net_input : 1", "inhibition : 1", "activation : 1", "output : 1",
               "depression : 1", "average : 1", "rcount : integer"]
        for p in range(len(thresholds[a])):
            eqs += [f"tpre{p} : 1", f"theta{p} : 1 (shared, constant)"]
        snap = a in learn_from and neural[a]
        if snap:
            eqs.append("o_snap : 1")
        into = [k for k, c in enumerate(net.classes) if c["to"] == a]
        for k in into:
            eqs += [f"S{k} : 1", f"w{k} : 1 (shared, constant)"]
        p = area["neuron"]
        if neural[a]:
            eqs += ["theta_I : 1 (shared, constant)", "eps_I : 1 (shared, constant)",
                    "theta_O : 1 (shared, constant)", "eps_O : 1 (shared, constant)",
                    "omega_S : 1 (shared, constant)", "v_D : 1 (shared, constant)",
                    "omega_D : 1 (shared, constant)", "theta_D : 1 (shared, constant)",
                    "g_ref : 1 (shared, constant)", "lam : 1 (shared, constant)",
                    "n_ref : integer (shared, constant)"]
        g = NeuronGroup(n, "\n".join(eqs), name=f"area_{area['name']}", namespace=ns)
        for q, th in enumerate(thresholds[a]):
            setattr(g, f"theta{q}", F(th))
        for k in into:
            setattr(g, f"w{k}", F(net.classes[k]["scale"]))
        if neural[a]:
            g.theta_I, g.eps_I = F(p["theta_inhibition"]), F(p["eps_inhibition"])
            g.theta_O, g.eps_O = F(p["theta_output"]), F(p["eps_output"])
            g.omega_S, g.v_D, g.omega_D = F(p["decay"]), F(p["depression_growth"]), F(p["depression_decay"])
            g.theta_D = F(p["depression_threshold"])
            gr = p.get("refractory_gain")
            g.g_ref = F(p["depression_threshold"] if gr is None else gr)
            g.lam = F(p["average_damping"])
            g.n_ref = int(p["refractory_cycles"])
            o0 = npr.sigmoid(F(0.0), p["theta_output"], p["eps_output"])
            g.output = o0
        # start: t_p (and the snapshot) from the outputs of the previous cycle.
        pre = [f"tpre{q} = sel(output > theta{q}, output - theta{q}, 0)" for q in range(len(thresholds[a]))]
        if snap:
            pre.append("o_snap = output")
        if pre:
            objects.append(g.run_regularly("\n".join(pre), when="start", order=0,
                                           name=f"pre_{area['name']}"))
        if neural[a]:
            exc = [k for k in into if net.classes[k]["sign"] == "excitatory"]
            inh = [k for k in into if net.classes[k]["sign"] == "inhibitory"]
            a_expr = " + ".join(f"w{k}*S{k}" for k in exc) or "0"
            i_expr = " + ".join(f"w{k}*S{k}" for k in inh) or "0"
            upd = [
                f"A_new = {a_expr}",
                f"I_new = {i_expr}",
                "gate = 1/(1 + exp((theta_I - I_new)/eps_I))",
                "d1 = v_D*activation + omega_D*depression",
                "r1 = sel(rcount == 0 and d1 > theta_D, n_ref, rcount)",
                "refr = r1 > 0",
                "r2 = sel(refr, r1 - 1, r1)",
                "d2 = sel(refr and r2 == 0, 0, d1)",
                "phi = sel(refr, g_ref, 1)",
                "s_new = relu(A_new*gate*phi + omega_S*activation)",
                "o_new = 1/(1 + exp((theta_O - s_new)/eps_O))",
                "avg_new = lam*s_new + (1 - lam)*average",
            ]
            assign = [("net_input", "A_new"), ("inhibition", "I_new"), ("activation", "s_new"),
                      ("output", "o_new"), ("depression", "d2"), ("average", "avg_new"),
                      ("rcount", "r2")]
            if every_cycle(area["schedule"]):
                upd += [f"{v} = {x}" for v, x in assign]
            else:
                upd.append(f"fire = {fire_expr(area['schedule'])}")
                upd += [f"{v} = sel(fire, {x}, {v})" for v, x in assign]
            objects.append(g.run_regularly("\n".join(upd), when="groups", order=0,
                                           name=f"update_{area['name']}"))
        groups.append(g)

    bench = check_cycles is None
    if bench:
        for a, area in enumerate(areas):
            if area["kind"] == "input":
                n = area["size"][0] * area["size"][1]
                i = np.arange(n, dtype=np.uint32)
                groups[a].output = npr.hash_uniform(npr.mix32(i ^ npr.mix32(np.array([a], np.uint32))))

    syns = []
    for k, c in enumerate(net.classes):
        m = c["m"]
        rows = np.repeat(np.arange(m.shape[0], dtype=np.int32), np.diff(m.indptr))
        model = f"c : 1\nS{k}_post = c * {tname(c)}_pre : 1 (summed)"
        l = c["learn"]
        if l is not None:
            model += ("\nrate : 1 (shared, constant)\nthq : 1 (shared, constant)"
                      "\nthp : 1 (shared, constant)"
                      "\nR0 : 1 (shared, constant)\nR1 : 1 (shared, constant)"
                      "\nR2 : 1 (shared, constant)\nR3 : 1 (shared, constant)")
        s = Synapses(groups[c["from"]], groups[c["to"]], model, name=f"class_{k}", namespace=ns)
        s.connect(i=m.indices.astype(np.int32), j=rows)
        s.c = m.data.astype(F)
        if l is not None:
            s.rate, s.thq, s.thp = F(l["rate"]), F(l["theta_post"]), F(l["theta_pre"])
            s.R0, s.R1, s.R2, s.R3 = [F(x) for x in l["rule"]]
            pre = "o_snap_pre" if (c["from"] in learn_from and neural[c["from"]]) else "output_pre"
            code = [
                f"opre = {pre}",
                "spost = average_post",
                "x = 2*c - 1",
                "y = 1 - x*x",
                "R = sel(opre > thp, sel(spost > thq, R0, R1), sel(spost > thq, R2, R3))",
                "dc = rate*(y*y)*abs(spost - thq)*abs(opre - thp)*R",
            ]
            if every_cycle(l["schedule"]):
                code.append("c = clamp01(c + dc)")
            else:
                code.append(f"c = sel({fire_expr(l['schedule'])}, clamp01(c + dc), c)")
            objects.append(s.run_regularly("\n".join(code), when="after_groups", order=0,
                                           name=f"learn_{k}"))
        syns.append(s)

    mons = []
    if not bench:
        for a, g in enumerate(groups):
            mons.append(StateMonitor(g, list(STAGES.values()), record=True, when="end", name=f"mon_{a}"))

    netw = b2.Network(groups, syns, objects, mons)
    if bench:
        if args.warmup > 0:
            netw.run(args.warmup * ms, profile=args.profile)
        netw.run(args.cycles * ms, profile=args.profile)
    else:
        netw.run(check_cycles * ms)
    t0 = time.perf_counter()
    b2.device.build(directory=args.build_dir, compile=True, run=True, with_output=False)
    total = time.perf_counter() - t0
    dev = b2.device
    make = dev.timers["compile"]["make"] or 0.0
    clean = dev.timers["compile"]["clean"] or 0.0
    run_binary = dev.timers["run_binary"] or 0.0
    out = {
        "run_s": dev._last_run_time,
        "process_s": run_binary,
        "compile_s": make + clean,
        "generate_s": total - make - clean - run_binary,
    }
    if bench and args.profile:
        prof = {}
        for name, dt in netw.profiling_info:
            prof[name] = float(dt / b2.second)
        out["profile_s"] = prof
    if not bench:
        out["groups"] = groups
        out["syns"] = syns
        out["mons"] = mons
    return out


def check(args):
    run = args.check
    rec = os.path.join(run, "record")
    cycles = np.load(os.path.join(rec, "cycles.npy"))
    net = npr.Net(args.dir)
    n_cycles = int(cycles[-1]) + 1
    res = build(net, args, check_cycles=n_cycles)
    worst = 0.0
    worst_at = None
    compared = 0
    bitwise = True
    # The first recorded cycle at which some value is off by more than the
    # tolerance, and where: what a divergence started from.
    first = None
    recorded = {}
    for f in sorted(os.listdir(rec)):
        if not f.endswith(".npy") or f in ("cycles.npy",) or f.startswith("arm."):
            continue
        area, stage = f[:-4].rsplit(".", 1)
        want = np.load(os.path.join(rec, f))
        a = net.index[area]
        got = np.asarray(getattr(res["mons"][a], STAGES[stage]), dtype=np.float32)  # [nodes, steps]
        recorded[(area, stage)] = (want, got)
        for k, t in enumerate(cycles):
            g = got[:, int(t)].reshape(want.shape[1:])
            w = want[k].astype(np.float32)
            diff = np.abs(g.astype(np.float64) - w)
            d = float(np.max(diff, initial=0.0))
            compared += g.size
            bitwise &= bool(np.array_equal(g.view(np.uint32), w.view(np.uint32)))
            if d > worst:
                worst, worst_at = d, f"{area}.{stage} cycle {int(t)}"
            if d > args.tolerance and (first is None or int(t) < first["cycle"]):
                node = int(np.argmax(diff.reshape(-1)))
                first = {"cycle": int(t), "area": area, "stage": stage, "node": node,
                         "nsp": float(w.reshape(-1)[node]), "brian2": float(g.reshape(-1)[node])}
    if first is not None:
        # The node's other stages then and a cycle before, from both.
        ctx = {}
        for (area, stage), (want, got) in recorded.items():
            if area != first["area"]:
                continue
            for k, t in enumerate(cycles):
                if first["cycle"] - 1 <= int(t) <= first["cycle"]:
                    ctx[f"{stage}@{int(t)}"] = [float(want[k].reshape(-1)[first["node"]]),
                                                float(got[first["node"], int(t)])]
        first["node_stages_nsp_brian2"] = ctx
    wmax, wat = 0.0, None
    wcompared = 0
    for c, s in zip(net.classes, res["syns"]):
        z = np.load(os.path.join(run, "links", "final", c["name"] + ".npz"))
        got = np.asarray(s.c[:], np.float32)
        if got.shape != z["data"].shape:
            raise SystemExit(f"{c['name']}: {got.size} synapses in Brian2, {z['data'].size} in nsp")
        d = float(np.max(np.abs(got.astype(np.float64) - z["data"]), initial=0.0))
        wcompared += got.size
        bitwise &= bool(np.array_equal(got.view(np.uint32), z["data"].astype(np.float32).view(np.uint32)))
        if d > wmax:
            wmax, wat = d, c["name"]
    print(json.dumps({"model": net.name, "engine": "brian2", "fp": args.fp, "cycles": n_cycles,
                      "max_state_diff": worst, "worst_stage": worst_at,
                      "max_weight_diff": wmax, "worst_class": wat,
                      "values_compared": compared, "weights_compared": wcompared,
                      "bit_identical": bitwise, "tolerance": args.tolerance,
                      "first_over_tolerance": first}))
    ok = worst <= args.tolerance and wmax <= args.tolerance
    return 0 if ok else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", nargs="?",
                    help="output directory of `nsp run MODEL --cycles 0 --out DIR`")
    ap.add_argument("--cycles", type=int, default=50)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--threads", type=int, default=os.cpu_count(),
                    help="OpenMP threads (default: every core)")
    ap.add_argument("--check", metavar="RUN", help="compare with a recorded nsp run instead of timing")
    ap.add_argument("--tolerance", type=float, default=1e-4)
    ap.add_argument("--profile", action="store_true",
                    help="Brian2's per-object profile of the timed and warm-up cycles")
    ap.add_argument("--fp", choices=["brian2", "strict"],
                    help="`brian2`: Brian2's default compiler flags (-O3 -ffast-math -march=native) "
                         "and code optimisations; `strict`: no -ffast-math, no contracted "
                         "multiply-adds, no loop-invariant rewriting (x/eps -> x*(1/eps)), so the "
                         "float32 operations are nsp's. Default: strict with --check, brian2 "
                         "when timing")
    ap.add_argument("--build-dir", help="Brian2's project directory (default: a temporary one, "
                    "removed); kept, it can be run again with --rerun")
    ap.add_argument("--rerun", metavar="BUILD_DIR",
                    help="run the compiled project of an earlier --build-dir again and time it")
    args = ap.parse_args()
    if args.rerun:
        return rerun(args.rerun)
    if args.fp is None:
        args.fp = "strict" if args.check else "brian2"
    if args.dir is None:
        ap.error("DIR is required")
    import brian2

    keep = args.build_dir is not None
    if not keep:
        args.build_dir = tempfile.mkdtemp(prefix="nsp_brian2_")
    try:
        if args.check:
            return check(args)
        net = npr.Net(args.dir)
        res = build(net, args)
        row = {"model": net.name, "engine": "brian2", "brian2": brian2.__version__,
               "threads": args.threads, "fp": args.fp, "nodes": net.nodes(),
               "synapses": net.synapses(), "cycles": args.cycles, "warmup": args.warmup,
               "s_per_cycle": res["run_s"] / args.cycles}
        row.update({k: v for k, v in res.items()})
        if keep:
            with open(os.path.join(args.build_dir, "nsp_brian2.json"), "w") as f:
                json.dump(row, f)
        print(json.dumps(row))
        return 0
    finally:
        if not keep:
            shutil.rmtree(args.build_dir, ignore_errors=True)


def rerun(build_dir):
    """Runs the compiled `main` of a `--build-dir` again (no generation, no
    compilation) and prints the row with this run's times."""
    import subprocess

    with open(os.path.join(build_dir, "nsp_brian2.json")) as f:
        row = json.load(f)
    t0 = time.perf_counter()
    subprocess.run(["./main"], cwd=build_dir, check=True, stdout=subprocess.DEVNULL)
    process = time.perf_counter() - t0
    with open(os.path.join(build_dir, "results", "last_run_info.txt")) as f:
        run_s = float(f.read().split()[0])
    row.update({"run_s": run_s, "process_s": process, "s_per_cycle": run_s / row["cycles"],
                "rerun": True})
    row.pop("profile_s", None)
    print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
