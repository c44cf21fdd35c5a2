#!/usr/bin/env python3
"""Collect the results of benches/peers/run.sh and print the side-by-side table.

For each N it reads, in OUT/N/:
  fexdem_bench.json     `fexdem bench --input packing.csv --threads 1 --json`
  lammps_time.log       LAMMPS timing run (its "Loop time of ..." line)
  lammps_time.dump      LAMMPS final x y z radius of the timing run
  fexdem_probe/history.csv, lammps_probe.log   the physics probes (optional):
                        kinetic energy and floor force every few steps.
With `run.sh --repeat R`, round k > 1 of the timing runs wrote the same names
with `.k` before the extension (fexdem_bench.2.json, lammps_time.2.log, ...):
the table gives each code's median rate over the rounds and the ratio of the
medians, and lists every round's ratio (its two runs were back to back).

Coordination of a LAMMPS run = 2 (number of pairs with |x_i - x_j| < r_i + r_j)
/ N from its final positions (the definition of fexdem's `coordination`,
particle-particle contacts only; `compute contact/atom` is unreliable in this
LAMMPS build, see shared/PEERS.md).

usage: compare.py OUT N [N ...]   (writes OUT/results.json, prints Markdown)
       compare.py --probe DIR [DIR ...]   (the probe time series of each DIR)
"""

import json
import math
import os
import re
import statistics
import sys


def rounds(directory, stem, ext):
    """The files stem.ext, stem.2.ext, stem.3.ext, ... of the rounds in
    `directory`, in round order (up to the first missing one)."""
    paths = []
    while True:
        tag = "" if not paths else f".{len(paths) + 1}"
        path = os.path.join(directory, f"{stem}{tag}.{ext}")
        if not os.path.exists(path):
            return paths
        paths.append(path)


def worst_share(paths):
    """The lowest CPU share of the timed processes `paths` (None if none is known)."""
    shares = [s for s in (cpu_share(p) for p in paths) if s is not None]
    return min(shares) if shares else None


def read_dump(path):
    """(x, y, z, r) of each atom of a LAMMPS `write_dump custom ... x y z radius`."""
    with open(path) as f:
        lines = f.read().splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    columns = lines[start].split()[2:]
    ix, iy, iz, ir = (columns.index(c) for c in ("x", "y", "z", "radius"))
    atoms = []
    for line in lines[start + 1:]:
        v = line.split()
        if v:
            atoms.append((float(v[ix]), float(v[iy]), float(v[iz]), float(v[ir])))
    return atoms


def coordination(atoms):
    """2 × (touching pairs) / N, by a cell grid of side 2 r_max (O(N))."""
    r_max = max(a[3] for a in atoms)
    side = 2.0 * r_max
    cells = {}
    for k, (x, y, z, r) in enumerate(atoms):
        cells.setdefault((math.floor(x / side), math.floor(y / side), math.floor(z / side)), []).append(k)
    touching = 0
    for (cx, cy, cz), members in cells.items():
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    other = cells.get((cx + dx, cy + dy, cz + dz))
                    if other is None:
                        continue
                    for i in members:
                        xi, yi, zi, ri = atoms[i]
                        for j in other:
                            if j <= i:
                                continue
                            xj, yj, zj, rj = atoms[j]
                            d2 = (xi - xj) ** 2 + (yi - yj) ** 2 + (zi - zj) ** 2
                            if d2 < (ri + rj) ** 2:
                                touching += 1
    return 2.0 * touching / len(atoms)


def lammps_loop(path):
    """(loop time s, steps, atoms) of the first 'Loop time of' line with steps > 0
    of a LAMMPS or LIGGGHTS log."""
    pattern = re.compile(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms")
    found = None
    with open(path) as f:
        for line in f:
            m = pattern.search(line)
            if m and int(m.group(3)) > 0 and found is None:
                found = (float(m.group(1)), int(m.group(3)), int(m.group(4)))
                if int(m.group(2)) != 1:
                    sys.exit(f"{path}: ran on {m.group(2)} procs, expected 1")
    if found is None:
        sys.exit(f"{path}: no 'Loop time of' line (did LAMMPS fail?)")
    return found


def lammps_thermo(path):
    """{step: {column: value}} of the thermo table of a LAMMPS log."""
    rows, header = {}, None
    with open(path) as f:
        for line in f:
            words = line.split()
            if words[:1] == ["Step"]:
                header = words
                continue
            if header and len(words) == len(header):
                try:
                    values = [float(w) for w in words]
                except ValueError:
                    header = None
                    continue
                rows[int(values[0])] = dict(zip(header, values))
            elif header and words[:2] == ["Loop", "time"]:
                header = None
    return rows


def fexdem_history(path):
    """{step: {column: value}} of a fexdem rve history.csv."""
    rows = {}
    with open(path) as f:
        header = f.readline().strip().split(",")
        for line in f:
            values = [float(v) for v in line.strip().split(",")]
            rows[int(values[0])] = dict(zip(header, values))
    return rows


def cpu_share(path):
    """(user + sys) / real of a process timed by run.sh's cpu_time, or None."""
    if not os.path.exists(path):
        return None
    try:
        real, user, system = (float(v) for v in open(path).read().split()[-3:])
    except ValueError:
        return None
    return (user + system) / real if real > 0 else None


def relative(a, b):
    """|a - b| / |b| (None when b is 0)."""
    return abs(a - b) / abs(b) if b != 0 else None


def probe(directory):
    """Kinetic energy and floor force of both probes at their common steps."""
    fex_path = os.path.join(directory, "fexdem_probe", "history.csv")
    lmp_path = os.path.join(directory, "lammps_probe.log")
    if not (os.path.exists(fex_path) and os.path.exists(lmp_path)):
        return None
    fex, lmp = fexdem_history(fex_path), lammps_thermo(lmp_path)
    steps = sorted(s for s in set(fex) & set(lmp) if s > 0)
    if not steps:
        return None
    series = []
    for s in steps:
        # fexdem reports the force on the wall, LAMMPS the force on the grains.
        series.append({
            "step": s,
            "ke_fexdem": fex[s]["kinetic_energy"], "ke_lammps": lmp[s]["v_ke"],
            "floor_fexdem": -fex[s]["wall0_fz"], "floor_lammps": lmp[s]["c_floorf[3]"],
            "coordination_fexdem": fex[s]["coordination"],
        })
    last = series[-1]
    return {
        "series": series,
        "final_step": last["step"],
        "ke_rel_diff": relative(last["ke_fexdem"], last["ke_lammps"]),
        "floor_rel_diff": relative(last["floor_fexdem"], last["floor_lammps"]),
        "floor_max_rel_diff": max(relative(r["floor_fexdem"], r["floor_lammps"]) or 0.0 for r in series),
    }


def one_size(out, n):
    directory = os.path.join(out, str(n))
    runs = []
    for path in rounds(directory, "fexdem_bench", "json"):
        with open(path) as f:
            runs.append(json.load(f))
    if not runs:
        sys.exit(f"{directory}: no fexdem_bench.json")
    fex = runs[0]
    rates = [r["particle_steps_per_second_per_core"] for r in runs]
    result = {
        "n": fex["n"], "steps": fex["steps"], "rounds": len(runs),
        "fexdem_cpu_share": worst_share(rounds(directory, "fexdem_time", "cpu")),
        "fexdem_wall_s": statistics.median(r["wall_s"] for r in runs),
        "fexdem_rate": statistics.median(rates), "fexdem_rates": rates,
        "fexdem_threads": fex["threads"], "fexdem_coordination": fex["coordination"],
    }
    for code in ("lammps", "liggghts"):
        logs = rounds(directory, f"{code}_time", "log")
        if not logs:
            continue
        loops = []
        for log in logs:
            loop, steps, atoms = lammps_loop(log)
            if atoms != fex["n"] or steps != fex["steps"]:
                sys.exit(f"{log}: {atoms} atoms x {steps} steps, fexdem ran {fex['n']} x {fex['steps']}")
            loops.append(loop)
        code_rates = [fex["n"] * fex["steps"] / loop for loop in loops]
        result.update({
            f"{code}_wall_s": statistics.median(loops), f"{code}_rate": statistics.median(code_rates),
            f"{code}_rates": code_rates,
            f"{code}_coordination": coordination(read_dump(os.path.join(directory, f"{code}_time.dump"))),
            f"{code}_cpu_share": worst_share(rounds(directory, f"{code}_time", "cpu")),
        })
        result[f"ratio_{code}"] = result["fexdem_rate"] / result[f"{code}_rate"]
        # (round k's two runs were back to back)
        result[f"ratios_{code}"] = [f / c for f, c in zip(rates, code_rates)]
    result["probe"] = probe(directory)
    return result


def fmt(value, spec):
    return "—" if value is None else format(value, spec)


def probe_series(directories):
    """Print the probe time series (KE, floor force, coordination) of each directory."""
    for directory in directories:
        p = probe(directory)
        if p is None:
            sys.exit(f"{directory}: no fexdem_probe/history.csv and lammps_probe.log")
        lammps_z = None
        dump = os.path.join(directory, "lammps_probe.dump")
        if os.path.exists(dump):
            lammps_z = coordination(read_dump(dump))
        twin_path = os.path.join(directory, "lammps_perturbed.log")
        twin = lammps_thermo(twin_path) if os.path.exists(twin_path) else {}
        print(f"{os.path.basename(directory)}:")
        print()
        print("| step | KE fexdem (J) | KE LAMMPS (J) | rel. diff | LAMMPS 1 nm twin: KE rel. diff | "
              "floor fexdem (N) | floor LAMMPS (N) | rel. diff | twin: floor rel. diff | Z fexdem |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in p["series"]:
            t = twin.get(r["step"])
            ke_twin = relative(t["v_ke"], r["ke_lammps"]) if t else None
            floor_twin = relative(t["c_floorf[3]"], r["floor_lammps"]) if t else None
            print(f"| {r['step']} | {r['ke_fexdem']:.4e} | {r['ke_lammps']:.4e} | "
                  f"{fmt(relative(r['ke_fexdem'], r['ke_lammps']), '.1%')} | {fmt(ke_twin, '.1%')} | "
                  f"{r['floor_fexdem']:.4e} | {r['floor_lammps']:.4e} | "
                  f"{fmt(relative(r['floor_fexdem'], r['floor_lammps']), '.2%')} | {fmt(floor_twin, '.2%')} | "
                  f"{r['coordination_fexdem']:.3f} |")
        print()
        if lammps_z is not None:
            print(f"Final coordination: fexdem {p['series'][-1]['coordination_fexdem']:.3f}, LAMMPS {lammps_z:.3f}")
            print()


def main():
    if len(sys.argv) >= 3 and sys.argv[1] == "--probe":
        probe_series(sys.argv[2:])
        return
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, sizes = sys.argv[1], [int(n) for n in sys.argv[2:]]
    results = [one_size(out, n) for n in sizes]
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(results, f, indent=1)
    print("Wall time (s) of the timed steps; rates in millions of particle-steps per second per core;")
    print("Z = mean coordination (particle-particle contacts) at the end of each run.")
    if any(r["rounds"] > 1 for r in results):
        print("Medians over the rounds of timing runs; fexdem/LAMMPS is the ratio of the medians.")
    print()
    print("| N | steps | wall fexdem | wall LAMMPS | wall LIGGGHTS | rate fexdem | rate LAMMPS | "
          "rate LIGGGHTS | fexdem/LAMMPS | fexdem/LIGGGHTS | Z fexdem | Z LAMMPS | Z LIGGGHTS |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in results:
        mega = lambda key: r.get(key) and r[key] / 1e6  # noqa: E731
        print(f"| {r['n']} | {r['steps']} | {r['fexdem_wall_s']:.3f} | {fmt(r.get('lammps_wall_s'), '.3f')} | "
              f"{fmt(r.get('liggghts_wall_s'), '.3f')} | {r['fexdem_rate'] / 1e6:.3f} | "
              f"{fmt(mega('lammps_rate'), '.3f')} | {fmt(mega('liggghts_rate'), '.3f')} | "
              f"{fmt(r.get('ratio_lammps'), '.2f')} | {fmt(r.get('ratio_liggghts'), '.2f')} | "
              f"{r['fexdem_coordination']:.3f} | {fmt(r.get('lammps_coordination'), '.3f')} | "
              f"{fmt(r.get('liggghts_coordination'), '.3f')} |")
    print()
    repeated = [r for r in results if r["rounds"] > 1 and r.get("ratios_lammps")]
    if repeated:
        print()
        print("fexdem/LAMMPS of each round (LAMMPS, then fexdem right after):",
              "; ".join(f"N = {r['n']}: " + ", ".join(f"{x:.2f}" for x in r["ratios_lammps"])
                        for r in repeated))
    print()
    print("CPU share of each timed process, (user + sys) / wall, set-up included (1.00: a core of its own;"
          " the lowest over the rounds):",
          ", ".join(f"N = {r['n']}: fexdem {fmt(r['fexdem_cpu_share'], '.2f')}, "
                    f"LAMMPS {fmt(r.get('lammps_cpu_share'), '.2f')}, "
                    f"LIGGGHTS {fmt(r.get('liggghts_cpu_share'), '.2f')}" for r in results))
    probes = [r for r in results if r["probe"]]
    if probes:
        print()
        print("Physics probe (same packing, same steps; fexdem `rve` history vs LAMMPS thermo):")
        print()
        print("| N | step | KE fexdem (J) | KE LAMMPS (J) | rel. diff | floor force fexdem (N) | "
              "floor force LAMMPS (N) | rel. diff | max rel. diff over run |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in probes:
            p = r["probe"]
            last = p["series"][-1]
            print(f"| {r['n']} | {p['final_step']} | {last['ke_fexdem']:.4e} | {last['ke_lammps']:.4e} | "
                  f"{fmt(p['ke_rel_diff'], '.1%')} | {last['floor_fexdem']:.4e} | {last['floor_lammps']:.4e} | "
                  f"{fmt(p['floor_rel_diff'], '.2%')} | {p['floor_max_rel_diff']:.2%} |")
    first, last = results[0], results[-1]
    if len(results) > 1:
        print()
        for code, name in (("fexdem", "fexdem"), ("lammps", "LAMMPS"), ("liggghts", "LIGGGHTS")):
            timed = [r for r in results if r.get(f"{code}_rate")]
            if len(timed) > 1:
                a, b = timed[0], timed[-1]
                print(f"Cost per particle-step, {name}: N = {a['n']} → {b['n']}: "
                      f"×{a[code + '_rate'] / b[code + '_rate']:.2f}")


if __name__ == "__main__":
    main()
