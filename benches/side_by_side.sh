#!/bin/sh
# nsp (multi-core CPU engine), Brian2 cpp_standalone (OpenMP, every core)
# and the NumPy/SciPy reference on the same grown networks, interleaved:
# each round times every model on `nsp bench`, `nsp run` (nothing recorded,
# no frames), Brian2 and NumPy one after the other, so all see the same
# machine conditions. Prints the JSON rows as they come, then per model the
# median seconds per cycle of each and the ratios.
#
#   cargo build --release
#   python3 -m venv /work/venv-brian2
#   /work/venv-brian2/bin/pip install 'numpy<2' brian2 scipy
#   sh benches/side_by_side.sh               # ROUNDS=3, MODELS="darwin3 edelman"
#   MODELS="darwin3 edelman sheet1024" ROUNDS=5 sh benches/side_by_side.sh
#
# Brian2's project is generated and compiled once per model before the
# rounds (the compile time is printed with its first row, not timed); each
# round runs the compiled program again (`brian2_reference.py --rerun`) and
# takes Brian2's own run time of the timed cycles. BRIAN2_FP (default
# "brian2 strict") says which builds: `brian2`, Brian2's default flags
# (-ffast-math); `strict`, the float32 operations of nsp, the build whose
# `--check` is bit-identical (row "brian2 strict").
#
# On a shared machine: WAIT_IDLE=95 waits (up to 2 minutes) before every
# timed command until the CPUs were at least 95% idle over 2 seconds;
# WORK=DIR keeps the grown networks and Brian2's compiled projects in DIR
# (reused by the next run with the same WORK) instead of a temporary one. `nsp run` times come from
# its manifest (`timing.simulate_s`, the run loop with its guard, no growth
# or files); its inputs stay 0 (no world in the scale models), where `nsp
# bench` puts a fixed pattern on them; the work per cycle is the same.
set -e
NSP=${NSP:-target/release/nsp}
PY=${PY:-/work/venv-brian2/bin/python}  # numpy, scipy, brian2
ROUNDS=${ROUNDS:-3}
MODELS=${MODELS:-"darwin3 edelman"}
BRIAN2_FP=${BRIAN2_FP:-"brian2 strict"}
if [ -n "$WORK" ]; then
    tmp=$WORK
    mkdir -p "$tmp"
else
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
fi
rows=$tmp/rows.jsonl
: >"$rows"

# Cycles per model: nsp (bench and run), Brian2, NumPy.
cycles() {
    case $1 in
    darwin3) echo 2000 300 60 ;;
    edelman) echo 300 60 15 ;;
    sheet1024) echo 40 10 4 ;;
    *) echo 200 50 10 ;;
    esac
}

emit() { tee -a "$rows"; }

# CPU idle percentage over 2 seconds, from /proc/stat.
idle_pct() {
    a=$(awk '/^cpu /{print $2+$3+$4+$5+$6+$7+$8+$9, $5+$6}' /proc/stat)
    sleep 2
    b=$(awk '/^cpu /{print $2+$3+$4+$5+$6+$7+$8+$9, $5+$6}' /proc/stat)
    echo "$a $b" | awk '{printf "%d", 100 * ($4 - $2) / ($3 - $1)}'
}
wait_idle() {
    [ -n "$WAIT_IDLE" ] || return 0
    n=0
    while [ "$(idle_pct)" -lt "$WAIT_IDLE" ] && [ $n -lt 60 ]; do n=$((n + 1)); done
}

echo "# $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores; $(uptime)" >&2
for m in $MODELS; do
    set -- $(cycles "$m")
    [ -f "$tmp/$m/manifest.json" ] ||
        "$NSP" run "assets/bench/$m.json" --cycles 0 --no-frames --quiet --out "$tmp/$m"
    for fp in $BRIAN2_FP; do
        if [ -f "$tmp/brian2-$m-$fp/nsp_brian2.json" ]; then
            # Compiled by an earlier run with this WORK: its build row.
            sed 's/^{/{"round": 0, /' "$tmp/brian2-$m-$fp/nsp_brian2.json" | emit
            echo | emit
            continue
        fi
        "$PY" benches/brian2_reference.py "$tmp/$m" --cycles "$2" --warmup 10 --fp "$fp" \
            --build-dir "$tmp/brian2-$m-$fp" | sed 's/^{/{"round": 0, /' | emit
    done
done
r=1
while [ $r -le "$ROUNDS" ]; do
    echo "# round $r: load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
    for m in $MODELS; do
        set -- $(cycles "$m")
        wait_idle
        "$NSP" bench "assets/bench/$m.json" --cycles "$1" --warmup 20 --json |
            sed "s/^{/{\"round\": $r, /" | emit
        wait_idle
        "$NSP" run "assets/bench/$m.json" --cycles "$1" --no-frames --quiet --force \
            --out "$tmp/run-$m" >/dev/null
        "$PY" -c '
import json, sys
m = json.load(open(sys.argv[1]))
t = m["timing"]
print(json.dumps({"round": int(sys.argv[2]), "model": m["model"]["name"], "engine": "nsp run",
                  "cycles": t["cycles"], "simulate_s": t["simulate_s"],
                  "s_per_cycle": t["simulate_s"] / t["cycles"]}))' "$tmp/run-$m/manifest.json" "$r" | emit
        for fp in $BRIAN2_FP; do
            wait_idle
            "$PY" benches/brian2_reference.py --rerun "$tmp/brian2-$m-$fp" |
                sed "s/^{/{\"round\": $r, /" | emit
        done
        wait_idle
        "$PY" benches/numpy_reference.py "$tmp/$m" --cycles "$3" --warmup 2 |
            sed "s/^{/{\"round\": $r, /" | emit
    done
    r=$((r + 1))
done
"$PY" - "$rows" <<'EOF'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
timed = [r for r in rows if r["round"] > 0]
models = list(dict.fromkeys(r["model"] for r in timed))
def name(r):
    if r["engine"] == "brian2":
        return "brian2" if r.get("fp") == "brian2" else "brian2 strict"
    return {"cpu": "nsp bench"}.get(r["engine"], r["engine"])
print()
print(f"{'model':<10} {'engine':<13} {'s/cycle (median)':>17} {'range':>23} {'vs nsp bench':>13}")
for m in models:
    per = {}
    for r in timed:
        if r["model"] == m:
            per.setdefault(name(r), []).append(r["s_per_cycle"])
    base = statistics.median(per["nsp bench"])
    for e in ["nsp bench", "nsp run", "brian2", "brian2 strict", "numpy"]:
        if e not in per:
            continue
        v = per[e]
        med = statistics.median(v)
        print(f"{m:<10} {e:<13} {med:>17.3e} {min(v):>11.3e}-{max(v):<11.3e} {med / base:>12.2f}x")
    # Ratios round by round (each round's engines ran back to back).
    for e in ["brian2", "brian2 strict", "numpy", "nsp run"]:
        rs = []
        for k in sorted(set(r["round"] for r in timed)):
            b = [r["s_per_cycle"] for r in timed if r["model"] == m and r["round"] == k and r["engine"] == "cpu"]
            x = [r["s_per_cycle"] for r in timed if r["model"] == m and r["round"] == k and name(r) == e]
            if b and x:
                rs.append(x[0] / b[0])
        if rs:
            print(f"{m:<10} {e + ' / nsp bench, per round':<36} " + " ".join(f"{x:.2f}" for x in rs))
    # The traffic model's bytes a second against the copy probe that the
    # same `nsp bench` row measured (issue 18's 50 % mark).
    probe = [r["gb_per_s"] / r["probe_gb_per_s"] for r in timed
             if r["model"] == m and r["engine"] == "cpu" and r.get("probe_gb_per_s")]
    if probe:
        print(f"{m:<10} {'of the copy probe, per round':<36} " + " ".join(f"{100 * x:.0f}%" for x in probe))
EOF
