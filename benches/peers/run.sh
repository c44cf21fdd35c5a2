#!/usr/bin/env bash
# Side-by-side benchmark of fexdem against LAMMPS (pair_style granular) and,
# where it installs, LIGGGHTS on the same settled packings, one core each.
# See benches/peers/README.md.
#
#   benches/peers/run.sh [--sizes "1000 8000 30000"] [--steps 2000] [--with-100k]
#                        [--out DIR] [--fexdem PATH] [--no-install] [--no-probe]
#                        [--fresh-packings] [--tile-above M] [--repeat R]
#
#   --sizes        particle counts (default "1000 8000 30000")
#   --steps        timed steps S of every run (default 2000)
#   --repeat       R rounds of timing runs per size, each round LAMMPS (and
#                  LIGGGHTS) then fexdem back to back (default 1); the table
#                  gives the median rate of each code and every round's ratio
#                  (a shared host changes speed by 10-30 % within minutes)
#   --with-100k    also time fexdem alone on 100,000 spheres (LAMMPS skipped there)
#   --out          results directory (default benches/peers/out); packings are
#                  cached there as packing_N.csv and reused unless --fresh-packings
#   --fexdem       use this fexdem binary instead of `cargo build --release`
#   --no-install   do not apt-get install lammps / liggghts
#   --no-probe     skip the physics probes (kinetic energy and floor force over
#                  time from `fexdem rve` and a second LAMMPS run)
#   --tile-above   sizes above M (default 8000) are not settled but built by
#                  tile.py (mirrored tiles of the largest settled size <= M);
#                  settling costs 6 CPU-minutes at N = 8,000, ~25 at 30,000,
#                  ~1.5 CPU-hours at 100,000, against seconds for the timed
#                  runs (--tile-above 30000 settles the 30,000 bed itself)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
sizes="1000 8000 30000"
steps=2000
with_100k=0
out="$here/out"
fexdem=""
install=1
probe=1
fresh=0
tile_above=8000
repeat=1
while [ $# -gt 0 ]; do
  case "$1" in
    --sizes) sizes="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --with-100k) with_100k=1; shift ;;
    --out) out="$2"; shift 2 ;;
    --fexdem) fexdem="$2"; shift 2 ;;
    --no-install) install=0; shift ;;
    --no-probe) probe=0; shift ;;
    --fresh-packings) fresh=1; shift ;;
    --tile-above) tile_above="$2"; shift 2 ;;
    --repeat) repeat="$2"; shift 2 ;;
    -h|--help) sed -n '2,27p' "$0"; exit 0 ;;
    *) echo "run.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
probe_every=$(( steps / 10 > 0 ? steps / 10 : 1 ))
case "$repeat" in
  ''|*[!0-9]*|0) echo "run.sh: --repeat takes a whole number of rounds >= 1, got '$repeat'" >&2; exit 2 ;;
esac

# 1. Peer codes from Debian.
if [ "$install" = 1 ]; then
  sudo=""; [ "$(id -u)" = 0 ] || sudo="sudo"
  if ! command -v lmp >/dev/null; then
    $sudo apt-get update
    $sudo apt-get install -y lammps python3
  fi
  if ! command -v liggghts >/dev/null; then
    $sudo apt-get install -y liggghts || echo "run.sh: liggghts does not install here; skipping it" >&2
  fi
fi
command -v lmp >/dev/null || { echo "run.sh: lmp (Debian package lammps) not found" >&2; exit 1; }
command -v python3 >/dev/null || { echo "run.sh: python3 not found" >&2; exit 1; }

# 2. fexdem.
if [ -z "$fexdem" ]; then
  (cd "$root" && cargo build --release)
  fexdem="$root/target/release/fexdem"
fi
[ -x "$fexdem" ] || { echo "run.sh: no fexdem binary at $fexdem" >&2; exit 1; }
fexdem="$(cd "$(dirname "$fexdem")" && pwd)/$(basename "$fexdem")"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
{
  echo "date: $(date -u '+%Y-%m-%d %H:%M:%S UTC')"
  echo "cpu: $(lscpu | sed -n 's/^Model name: *//p') ($(nproc) cores)"
  echo "load: $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "lammps: $(dpkg-query -W -f '${Version}' lammps 2>/dev/null || echo unknown)"
  echo "liggghts: $(dpkg-query -W -f '${Version}' liggghts 2>/dev/null || echo not installed)"
  echo "fexdem: $fexdem ($(cd "$root" && git rev-parse --short HEAD 2>/dev/null || echo unknown))"
  echo "steps: $steps"
  echo "rounds: $repeat"
} | tee "$out/machine.txt"

# 3. Per size: packing, LAMMPS timing run, fexdem timing run, probes.
export OMP_NUM_THREADS=1
# cpu_time FILE CMD...: run CMD, write "real user sys" (s) of the whole process
# to FILE: (user + sys) / real < 1 means the run had to share its core.
cpu_time() {
  local file="$1"; shift
  local TIMEFORMAT='%R %U %S'
  { time "$@" ; } 2> "$file"
}
run_size() {
  local n="$1" lammps="$2" dir="$out/$1"
  local packing="$out/packing_$n.csv"
  rm -rf "$dir"   # results of an earlier run (the packings live in $out)
  mkdir -p "$dir"
  if [ "$fresh" = 1 ] || [ ! -s "$packing" ]; then
    if [ "$n" -le "$tile_above" ]; then
      echo "== N = $n: settling a packing (fexdem bench --export) ..."
      "$fexdem" bench --n "$n" --export "$packing" --steps 10 --json > "$dir/export.json"
    else
      local source="" m
      for m in $sizes; do
        if [ "$m" -le "$tile_above" ] && [ -s "$out/packing_$m.csv" ] && { [ -z "$source" ] || [ "$m" -gt "$source" ]; }; then
          source="$m"
        fi
      done
      [ -n "$source" ] || { echo "run.sh: N = $n needs a settled size <= $tile_above in --sizes to tile" >&2; exit 1; }
      echo "== N = $n: tiling the settled packing of N = $source"
      python3 "$here/tile.py" "$out/packing_$source.csv" "$n" "$packing" | tee "$dir/tiled_from.txt"
    fi
  fi
  [ "$lammps" = 1 ] && python3 "$here/to_lammps.py" "$packing" "$dir/packing.data" "$dir/walls.lmp"
  local round tag
  for round in $(seq 1 "$repeat"); do
    # (round 1 writes the plain names, round k > 1 the names with .k)
    tag=""; [ "$round" = 1 ] || tag=".$round"
    if [ "$lammps" = 1 ]; then
      echo "== N = $n: LAMMPS, $steps steps, 1 core (round $round of $repeat)"
      (cd "$dir" && cpu_time "lammps_time$tag.cpu" lmp -in "$here/bench.lmp" -log "lammps_time$tag.log" -screen none \
          -var data packing.data -var walls walls.lmp -var steps "$steps" \
          -var thermo "$steps" -var dump "lammps_time$tag.dump" -var probe 0)
      if command -v liggghts >/dev/null; then
        echo "== N = $n: LIGGGHTS, $steps steps, 1 core (round $round of $repeat)"
        (cd "$dir" && cpu_time "liggghts_time$tag.cpu" liggghts -in "$here/bench.liggghts" -log "liggghts_time$tag.log" -screen none \
            -var data packing.data -var walls walls.lmp -var steps "$steps" \
            -var thermo "$steps" -var dump "liggghts_time$tag.dump")
      fi
    fi
    echo "== N = $n: fexdem, $steps steps, 1 thread (round $round of $repeat)"
    cpu_time "$dir/fexdem_time$tag.cpu" "$fexdem" bench --input "$packing" --steps "$steps" --threads 1 --json > "$dir/fexdem_bench$tag.json"
    cat "$dir/fexdem_bench$tag.json"
  done
  if [ "$probe" = 1 ] && [ "$lammps" = 1 ]; then
    echo "== N = $n: physics probes (history every $probe_every steps)"
    (cd "$dir" && lmp -in "$here/bench.lmp" -log lammps_probe.log -screen none \
        -var data packing.data -var walls walls.lmp -var steps "$steps" \
        -var thermo "$probe_every" -var dump lammps_probe.dump -var probe 1)
    # fexdem's step counter counts moves: S + 1 steps end with forces at x_S.
    python3 "$here/probe_config.py" "$packing" "$((steps + 1))" "$probe_every" "$dir/probe.toml"
    rm -rf "$dir/fexdem_probe"
    "$fexdem" rve "$dir/probe.toml" --out "$dir/fexdem_probe" --threads 1 --quiet
  fi
}

all=""
for n in $sizes; do
  run_size "$n" 1
  all="$all $n"
done
if [ "$with_100k" = 1 ]; then
  run_size 100000 0
  all="$all 100000"
fi

# 4. The table.
python3 "$here/compare.py" "$out" $all | tee "$out/table.md"
