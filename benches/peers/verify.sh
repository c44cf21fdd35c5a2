#!/usr/bin/env bash
# Physics check of the peer benchmark before timing anything:
#  1. restitution.py: LAMMPS' single-impact Hertz law (contact time and peak
#     force against theory, undamped) and its restitution with bench.lmp's
#     Tsuji input (fexdem's is calibrated to e = 0.5 exactly);
#  2. on one packing, S steps with a history every S/10 steps in both codes
#     (`fexdem rve` with probe_config.py, LAMMPS bench.lmp with probe = 1),
#     frictionless (mu = 0), mu = 0.5 (the benchmark) and mu = 100 (contacts
#     stick): kinetic energy, floor force and final coordination side by side,
#     and a LAMMPS twin with every atom displaced by up to 1 nm, to show how
#     much of a difference is chaos.
#
#   benches/peers/verify.sh [--n 1000] [--steps 2000] [--out DIR] [--fexdem PATH]
# Uses (or creates) OUT/packing_N.csv as run.sh does.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
n=1000
steps=2000
out="$here/out"
fexdem=""
while [ $# -gt 0 ]; do
  case "$1" in
    --n) n="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --fexdem) fexdem="$2"; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "verify.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
command -v lmp >/dev/null || { echo "verify.sh: lmp not found (run.sh installs Debian's lammps)" >&2; exit 1; }
if [ -z "$fexdem" ]; then
  (cd "$root" && cargo build --release)
  fexdem="$root/target/release/fexdem"
fi
fexdem="$(cd "$(dirname "$fexdem")" && pwd)/$(basename "$fexdem")"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
export OMP_NUM_THREADS=1
every=$(( steps / 10 > 0 ? steps / 10 : 1 ))

python3 "$here/restitution.py"
echo

packing="$out/packing_$n.csv"
if [ ! -s "$packing" ]; then
  "$fexdem" bench --n "$n" --export "$packing" --steps 10 --json > /dev/null
fi
dirs=""
for mu in 0.0 0.5 100; do
  dir="$out/verify_${n}_mu$mu"
  mkdir -p "$dir"
  python3 "$here/to_lammps.py" "$packing" "$dir/packing.data" "$dir/walls.lmp"
  (cd "$dir" && lmp -in "$here/bench.lmp" -log lammps_probe.log -screen none \
      -var data packing.data -var walls walls.lmp -var steps "$steps" -var thermo "$every" \
      -var dump lammps_probe.dump -var probe 1 -var mu "$mu")
  (cd "$dir" && lmp -in "$here/bench.lmp" -log lammps_perturbed.log -screen none \
      -var data packing.data -var walls walls.lmp -var steps "$steps" -var thermo "$every" \
      -var dump lammps_perturbed.dump -var probe 1 -var mu "$mu" -var perturb 1e-9)
  python3 "$here/probe_config.py" "$packing" "$((steps + 1))" "$every" "$dir/probe.toml" "$mu"
  rm -rf "$dir/fexdem_probe"
  "$fexdem" rve "$dir/probe.toml" --out "$dir/fexdem_probe" --threads 1 --quiet
  dirs="$dirs $dir"
done
python3 "$here/compare.py" --probe $dirs
