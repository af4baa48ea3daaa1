#!/bin/sh
# nsp (multi-core CPU engine) and the NumPy/SciPy reference on the same
# grown networks, one model after the other, ROUNDS times, so both see the
# same machine conditions. Prints JSON lines: nsp bench rows and numpy rows.
#
#   cargo build --release && pip install numpy scipy
#   sh benches/side_by_side.sh            # ROUNDS=3 by default
set -e
NSP=${NSP:-target/release/nsp}
ROUNDS=${ROUNDS:-3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# model, nsp cycles, numpy cycles
set -- darwin3 1000 100 edelman 200 20 sheet1024 40 5
while [ $# -gt 0 ]; do
    m=$1 nc=$2 pc=$3
    shift 3
    "$NSP" run "assets/bench/$m.json" --cycles 0 --no-frames --quiet --out "$tmp/$m"
    r=0
    while [ $r -lt "$ROUNDS" ]; do
        "$NSP" bench "assets/bench/$m.json" --cycles "$nc" --warmup 10 --json
        python3 benches/numpy_reference.py "$tmp/$m" --cycles "$pc" --warmup 2
        r=$((r + 1))
    done
    rm -rf "${tmp:?}/$m"
done
