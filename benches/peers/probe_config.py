#!/usr/bin/env python3
"""Write the `fexdem rve` config that reruns `fexdem bench --input packing.csv`
with a history: the same quartz (E = 45 GPa, nu = 0.25, rho = 2650, mu = 0.5
against grains and walls, restitution 0.5), the same five walls (floor and
four sides at the packing's extent, see to_lammps.wall_planes), gravity,
dt = 5e-7 s, Verlet skin 2.5e-4 m, from rest, no contact history, for
`steps` steps with a history row every `every` steps. It gives the kinetic
energy, the floor force and the coordination over time, to compare with the
LAMMPS probe run (timing runs use `fexdem bench`, which prints none of them).

usage: probe_config.py packing.csv steps every out.toml [friction]
(friction: grain-grain and grain-wall, default 0.5)
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from to_lammps import read_packing, wall_planes  # noqa: E402

TEMPLATE = """# fexdem rve probe of {packing} (written by benches/peers/probe_config.py)
[run]
dt = 5.0e-7
steps = {steps}
output_every = {every}
skin = 2.5e-4

[[material]]
name = "quartz"
young = 4.5e10
poisson = 0.25
density = 2650.0
friction = {friction}
wall_friction = {friction}
restitution = 0.5

[particles]
file = "{packing_abs}"
material = "quartz"

{walls}
[gravity]
g = [0.0, 0.0, -9.81]

[scenario]
kind = "free"

[output]
vtk = false
"""


def main():
    if len(sys.argv) not in (5, 6):
        sys.exit(__doc__)
    packing, steps, every, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    friction = float(sys.argv[5]) if len(sys.argv) == 6 else 0.5
    xlo, xhi, ylo, yhi, zfloor, _ = wall_planes(read_packing(packing))
    # The floor first (wall0), then x-, x+, y-, y+, as fexdem bench orders them.
    planes = [
        ((0.0, 0.0, zfloor), (0.0, 0.0, 1.0)),
        ((xlo, 0.0, 0.0), (1.0, 0.0, 0.0)),
        ((xhi, 0.0, 0.0), (-1.0, 0.0, 0.0)),
        ((0.0, ylo, 0.0), (0.0, 1.0, 0.0)),
        ((0.0, yhi, 0.0), (0.0, -1.0, 0.0)),
    ]
    walls = ""
    for point, normal in planes:
        p = ", ".join(f"{v:.17g}" for v in point)
        n = ", ".join(f"{v:.1f}" for v in normal)
        walls += f'[[wall]]\npoint = [{p}]\nnormal = [{n}]\nmaterial = "quartz"\n\n'
    with open(out, "w") as f:
        f.write(TEMPLATE.format(packing=packing, packing_abs=os.path.abspath(packing),
                                steps=steps, every=every, walls=walls, friction=friction))


if __name__ == "__main__":
    main()
