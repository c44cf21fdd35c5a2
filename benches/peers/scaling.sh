#!/usr/bin/env bash
# How fexdem's cost grows with N and with the thread count, and its memory:
# `fexdem bench --input packing_N.csv` on the packings of run.sh (settled or
# tiled), 1 and 2 threads, best of R repetitions each; the peak resident set
# (GNU time's %M) of a 10-step run per size. Prints one markdown table.
#
#   benches/peers/scaling.sh [--sizes "1000 8000 30000 100000"] [--steps 2000]
#                            [--repeat 2] [--out DIR] [--fexdem PATH]
#
# Needs OUT/packing_N.csv (run.sh makes them; --with-100k for 100,000).
# Run it on a quiet machine: with other work on the cores the second thread
# has no core of its own and the speed-up means nothing (the load average is
# printed with the table).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
sizes="1000 8000 30000 100000"
steps=2000
repeat=2
out="$here/out"
fexdem="$root/target/release/fexdem"
while [ $# -gt 0 ]; do
  case "$1" in
    --sizes) sizes="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --repeat) repeat="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --fexdem) fexdem="$2"; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "scaling.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -x "$fexdem" ] || { echo "scaling.sh: no fexdem binary at $fexdem (cargo build --release)" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "scaling.sh: needs GNU time (apt-get install time)" >&2; exit 1; }
rate() { python3 -c 'import json,sys; print(json.load(sys.stdin)["particle_steps_per_second_per_core"])'; }
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg); fexdem $(cd "$root" && git rev-parse --short HEAD); $steps steps, best of $repeat"
echo
echo "| N | rate 1 thread (M particle-steps/s) | rate 2 threads (M/s per core) | 2-thread speed-up | cost / cost at first N (1 thread) | peak RSS (MiB) | bytes per particle |"
echo "|---:|---:|---:|---:|---:|---:|---:|"
first=""
for n in $sizes; do
  packing="$out/packing_$n.csv"
  [ -s "$packing" ] || { echo "scaling.sh: no $packing (run.sh first)" >&2; exit 1; }
  best1=0; best2=0
  for _ in $(seq "$repeat"); do
    r1=$("$fexdem" bench --input "$packing" --steps "$steps" --threads 1 --json | rate)
    r2=$("$fexdem" bench --input "$packing" --steps "$steps" --threads 2 --json | rate)
    best1=$(python3 -c "print(max($best1, $r1))"); best2=$(python3 -c "print(max($best2, $r2))")
  done
  rss_kib=$( { /usr/bin/time -f '%M' "$fexdem" bench --input "$packing" --steps 10 --threads 1 --json > /dev/null; } 2>&1 | tail -1)
  [ -n "$first" ] || first="$best1"
  python3 - "$n" "$best1" "$best2" "$first" "$rss_kib" <<'PY'
import sys
n, r1, r2, first, rss = int(sys.argv[1]), *map(float, sys.argv[2:6])
# --threads 2 reports per core: the speed-up is 2 r2 / r1
print(f"| {n} | {r1/1e6:.2f} | {r2/1e6:.2f} | {2*r2/r1:.2f} | {first/r1:.2f} | {rss/1024:.1f} | {rss*1024/n:.0f} |")
PY
done
echo
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"
