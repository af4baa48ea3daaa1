#!/bin/sh
# The GPU checks for a machine with a hardware GPU, as one short script:
# the GPU tests against the CPU reference on that adapter, then nsp bench
# of every model on both engines, its GPU rows measured against the
# device's own copy bandwidth ("probe": "device"). Prebuilt binaries travel
# in .device/ (the machine may have no Rust toolchain and no network):
#
#   cargo build --release && cargo test --release --no-run
#   mkdir -p .device && cp target/release/nsp .device/
#   for t in gpu_equivalence gpu_memory checkpoint; do
#       cp "$(ls -t target/release/deps/$t-* | grep -v '\.d$' | head -1)" .device/$t
#   done
#   echo /.device/ >> .git/info/exclude
#   # then, on the device machine, from the repository root:
#   sh benches/device_check.sh          # writes $OUT (or ./device-out)
#
# About 3-5 minutes on a recent GPU; CYCLES scales the bench. The test
# binaries read assets through the path they were built in (BUILT_IN,
# default /work/main), which is linked to this checkout if it is missing.
set -e
OUT=${OUT:-device-out}
BIN=${BIN:-.device}
CYCLES=${CYCLES:-200}
BUILT_IN=${BUILT_IN:-/work/main}
mkdir -p "$OUT"
if [ ! -e "$BUILT_IN" ]; then
    mkdir -p "$(dirname "$BUILT_IN")" && ln -s "$PWD" "$BUILT_IN"
fi
{
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>/dev/null || true
    "$BIN/nsp" --version
} >"$OUT/machine.txt" 2>&1
export NSP_REQUIRE_GPU=1
for t in gpu_equivalence gpu_memory checkpoint; do
    if [ -x "$BIN/$t" ]; then
        "$BIN/$t" --test-threads 4 >>"$OUT/tests.txt" 2>&1 || echo "FAILED: $t" >>"$OUT/tests.txt"
    fi
done
"$BIN/nsp" bench --engines cpu,gpu --cycles 2000 --warmup 100 --json >"$OUT/bench.jsonl"
"$BIN/nsp" bench assets/bench/darwin3.json --engines cpu,gpu --cycles "$CYCLES" --warmup 20 --json >>"$OUT/bench.jsonl"
"$BIN/nsp" bench assets/bench/edelman.json assets/bench/sheet1024.json --engines cpu,gpu \
    --cycles "$CYCLES" --warmup 10 --json >>"$OUT/bench.jsonl"
grep -h "test result\|FAILED" "$OUT/tests.txt" || true
cat "$OUT/bench.jsonl"
