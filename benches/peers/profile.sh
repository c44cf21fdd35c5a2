#!/usr/bin/env bash
# Where fexdem's time goes: sample `fexdem bench --input packing_N.csv` on one
# thread with `perf record` (software clock, 999 Hz; works in VMs without
# hardware counters) and charge every sample to the engine function it runs
# in (phases.py). Falls back to `valgrind --tool=callgrind` (instruction
# counts) when perf cannot record.
#
#   benches/peers/profile.sh [--n 8000] [--steps 2000] [--out DIR] [--fexdem PATH]
# Needs OUT/packing_N.csv (run.sh or verify.sh make it). The set-up (reading
# the packing, calibrating the damping) is in the profile too; use enough
# steps that it is small.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
n=8000
steps=2000
out="$here/out"
fexdem="$root/target/release/fexdem"
while [ $# -gt 0 ]; do
  case "$1" in
    --n) n="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --fexdem) fexdem="$2"; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) echo "profile.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
packing="$out/packing_$n.csv"
[ -s "$packing" ] || { echo "profile.sh: no $packing (run run.sh or verify.sh first)" >&2; exit 1; }
cmd=("$fexdem" bench --input "$packing" --steps "$steps" --threads 1 --json)
if command -v perf >/dev/null && perf record -o /dev/null true >/dev/null 2>&1; then
  perf record -F 999 -o "$out/perf_$n.data" "${cmd[@]}"
  echo "Samples by engine function, rayon closures resolved through their inlined frames"
  echo "(perf, $n spheres, $steps steps, 1 thread; phases.py):"
  python3 "$here/phases.py" "$out/perf_$n.data" "$fexdem" 20
else
  valgrind --tool=callgrind --callgrind-out-file="$out/callgrind_$n.out" "${cmd[@]}"
  callgrind_annotate "$out/callgrind_$n.out" | head -40
fi
