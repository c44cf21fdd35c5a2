#!/usr/bin/env python3
"""Check the LAMMPS contact law of bench.lmp on single head-on collisions.

1. Undamped (damping viscoelastic 0): contact duration and peak force of a
   grain-grain and a grain-wall impact against Hertz theory,
   t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5), F_max = 4/3 E* sqrt(R*) d_max^(3/2),
   d_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), with E* = 2.4e10 Pa: this
   shows the wall-E workaround of shared/PEERS.md gives the wall E* = 2.4e10.
2. Damped (Tsuji input of bench.lmp, limit_damping): the measured restitution
   e = -v_out / v_in, to compare with fexdem's calibrated e = 0.5, at three
   impact speeds (a Hertz spring with Tsuji damping gives a speed-independent e).

Sampling every step with dt = 1e-8 s (t_c ≈ 2.5e-5 s, so t_c is resolved
to 0.05 %). usage: restitution.py [tsuji_input]  (default: the one in bench.lmp)
"""

import math
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
E_STAR = 2.4e10  # Pa: E / (2 (1 - nu^2)), E = 45 GPa, nu = 0.25
DENSITY = 2650.0
DT = 1.0e-8


def bench_tsuji():
    text = open(os.path.join(HERE, "bench.lmp")).read()
    return float(re.search(r"variable\s+tsuji\s+equal\s+(\S+)", text).group(1))


def law(damped, tsuji):
    """(pair law, wall law) strings as in bench.lmp, or undamped."""
    damping = f"damping tsuji limit_damping" if damped else "damping viscoelastic"
    e = tsuji if damped else 0.0
    pair = f"hertz/material 4.5e10 {e} 0.25 tangential mindlin/force NULL 0.49487 0.5 {damping}"
    wall = f"granular hertz/material 3.6e10 {e} 0.25 tangential mindlin/force 4.1142857e10 0.49487 0.5 {damping}"
    return pair, wall


def run(kind, v, damped, tsuji):
    """Thermo rows (step, velocity of atom 1 along the impact, force on atom 1)."""
    r1, r2 = 2.0e-3, 1.5e-3
    pair_law, wall_law = law(damped, tsuji)
    if kind == "pair":
        atoms = f"1 1 {2*r1} {DENSITY} {-r1 - 1e-9} 0 0.01\n2 1 {2*r2} {DENSITY} {r2 + 1e-9} 0 0.01\n"
        velocities = f"1 {v/2} 0 0 0 0 0\n2 {-v/2} 0 0 0 0 0\n"
        extra, speed, force = "", "vx[1]", "fx[1]"
    else:
        atoms = f"1 1 {2*r1} {DENSITY} 0 0 {r1 + 1e-9}\n"
        velocities = f"1 0 0 {-v} 0 0 0\n"
        extra = f"fix floor all wall/gran {wall_law} zplane 0.0 NULL\n"
        speed, force = "vz[1]", "fz[1]"
    n_atoms = 2 if kind == "pair" else 1
    data = (f"restitution probe\n\n{n_atoms} atoms\n1 atom types\n\n-0.01 0.01 xlo xhi\n"
            f"-0.01 0.01 ylo yhi\n0.0 0.02 zlo zhi\n\nAtoms # sphere\n\n{atoms}\nVelocities\n\n{velocities}")
    t_c = contact_time(kind, v)
    steps = int(1.5 * t_c / DT) + 10
    script = f"""units si
atom_style sphere
atom_modify map array
boundary f f f
newton off
comm_modify vel yes
read_data probe.data
neighbor 2.5e-4 bin
neigh_modify delay 0 every 1 check yes
pair_style granular
pair_coeff * * {pair_law}
{extra}fix int all nve/sphere
timestep {DT}
variable s equal {speed}
variable f equal {force}
thermo_style custom step v_s v_f
thermo_modify format float %.12g
thermo 1
run {steps}
"""
    with tempfile.TemporaryDirectory() as tmp:
        open(os.path.join(tmp, "probe.data"), "w").write(data)
        open(os.path.join(tmp, "probe.in"), "w").write(script)
        subprocess.run(["lmp", "-in", "probe.in", "-log", "probe.log", "-screen", "none"],
                       cwd=tmp, check=True)
        rows, on = [], False
        for line in open(os.path.join(tmp, "probe.log")):
            w = line.split()
            if w[:1] == ["Step"]:
                on = True
                continue
            if on and len(w) == 3:
                try:
                    rows.append(tuple(float(x) for x in w))
                except ValueError:
                    on = False
            elif w[:2] == ["Loop", "time"]:
                on = False
    return rows


def masses_radii(kind):
    r1, r2 = 2.0e-3, 1.5e-3
    m1 = DENSITY * 4.0 / 3.0 * math.pi * r1 ** 3
    if kind == "wall":
        return m1, r1, m1
    m2 = DENSITY * 4.0 / 3.0 * math.pi * r2 ** 3
    return m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2), m1


def contact_time(kind, v):
    m, r, _ = masses_radii(kind)
    return 2.868 * (m * m / (r * E_STAR ** 2 * v)) ** 0.2


def peak_force(kind, v):
    m, r, _ = masses_radii(kind)
    d = (15.0 * m * v * v / (16.0 * E_STAR * math.sqrt(r))) ** 0.4
    return 4.0 / 3.0 * E_STAR * math.sqrt(r) * d ** 1.5


def main():
    tsuji = float(sys.argv[1]) if len(sys.argv) > 1 else bench_tsuji()
    print("Undamped Hertz impacts (E* = 2.4e10 Pa):")
    print("| contact | v (m/s) | t_c LAMMPS (s) | t_c Hertz (s) | rel. | F_max LAMMPS (N) | F_max Hertz (N) | rel. |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for kind in ("pair", "wall"):
        for v in (0.1, 1.0):
            rows = run(kind, v, False, tsuji)
            touching = [r for r in rows if r[2] != 0.0]
            t_c = len(touching) * DT
            f_max = max(abs(r[2]) for r in rows)
            tt, ft = contact_time(kind, v), peak_force(kind, v)
            print(f"| {kind} | {v} | {t_c:.5e} | {tt:.5e} | {abs(t_c - tt) / tt:.2%} | "
                  f"{f_max:.5g} | {ft:.5g} | {abs(f_max - ft) / ft:.2%} |")
    print()
    print(f"Restitution with Tsuji input {tsuji} and limit_damping (fexdem: e = 0.5 exactly):")
    print("| contact | v (m/s) | e LAMMPS |")
    print("|---|---:|---:|")
    for kind in ("pair", "wall"):
        for v in (0.01, 0.1, 1.0):
            rows = run(kind, v, True, tsuji)
            v_in = rows[0][1]
            v_out = rows[-1][1]
            if kind == "pair":
                # atom 1 of mass m1 in the centre-of-mass frame: e = -u_out / u_in
                m, _, m1 = masses_radii(kind)
                m2 = m * m1 / (m1 - m)
                vcm = (m1 * (v / 2) + m2 * (-v / 2)) / (m1 + m2)
                e = -(v_out - vcm) / (v_in - vcm)
            else:
                e = -v_out / v_in
            print(f"| {kind} | {v} | {e:.4f} |")


if __name__ == "__main__":
    main()
