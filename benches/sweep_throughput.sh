#!/usr/bin/env bash
# A 64-instance Neurobot II sweep (8 x 8 visual calibrations, one seed, so
# one topology grown once) against the same 64 runs as 64 sequential
# `nsp run --backend cpu` processes, side by side in one script, on the
# CPU. Prints both wall times, the ratio and lscpu's model name.
# Usage: benches/sweep_throughput.sh [CYCLES] (default 2000, the model's).
set -euo pipefail
cd "$(dirname "$0")/.."
CYCLES=${1:-2000}
NSP=${NSP:-target/release/nsp}
[ -x "$NSP" ] || cargo build --release --bin nsp
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
python3 - "$WORK" "$CYCLES" <<'PY'
import json, sys
work, cycles = sys.argv[1], int(sys.argv[2])
exc = [0.5 + 0.5 * i for i in range(8)]
inh = [2.0 + 1.0 * i for i in range(8)]
spec = {"model": None, "mode": "grid",
        "parameters": {"areas.visual.calibration.excitatory": exc,
                       "areas.visual.calibration.inhibitory": inh},
        "seeds": [1991], "cycles": cycles,
        "measures": [{"name": "visual_mean", "area": "visual", "stage": "output", "stat": "mean", "from": 0}],
        "record": None}
json.dump(spec, open(f"{work}/spec.json", "w"))
PY
"$NSP" model dump > "$WORK/base.json"
python3 - "$WORK" <<'PY'
import json, sys
work = sys.argv[1]
base = json.load(open(f"{work}/base.json"))
spec = json.load(open(f"{work}/spec.json"))
k = 0
for e in spec["parameters"]["areas.visual.calibration.excitatory"]:
    for i in spec["parameters"]["areas.visual.calibration.inhibitory"]:
        m = json.loads(json.dumps(base))
        v = next(a for a in m["areas"] if a["name"] == "visual")
        v["calibration"]["excitatory"] = e
        v["calibration"]["inhibitory"] = i
        json.dump(m, open(f"{work}/m{k:02d}.json", "w"))
        k += 1
PY
t0=$(date +%s.%N)
"$NSP" sweep "$WORK/spec.json" --out "$WORK/sweep" --backend cpu --quiet
t1=$(date +%s.%N)
for k in $(seq -w 0 63); do
  # The same work: no frames, and only one recorded stage every 1000 cycles.
  "$NSP" run "$WORK/m$k.json" --backend cpu --seed 1991 --cycles "$CYCLES" --no-frames \
    --record visual.output --record-every 1000 --quiet --out "$WORK/run$k"
done
t2=$(date +%s.%N)
python3 - "$t0" "$t1" "$t2" "$CYCLES" <<'PY'
import sys, subprocess
t0, t1, t2, cycles = map(float, sys.argv[1:5])
sweep, seq = t1 - t0, t2 - t1
cpu = next((l.split(":", 1)[1].strip() for l in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines() if l.startswith("Model name")), "unknown")
print(f"cpu: {cpu}")
print(f"64 Neurobot II runs x {int(cycles)} cycles: nsp sweep {sweep:.2f} s, 64 x nsp run {seq:.2f} s, ratio {seq / sweep:.2f}x")
PY
