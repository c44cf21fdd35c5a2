#!/usr/bin/env python3
"""Convert a fexdem packing CSV (x,y,z,r with a header, SI units) into a
LAMMPS data file (atom_style sphere) and a LAMMPS include file with the wall
planes of `fexdem bench`.

fexdem bench puts, for a packing read with --input, a floor at
z = min(0, min_i(z_i - r_i)) and four side walls at the particles' horizontal
extent min_i(x_i - r_i), max_i(x_i + r_i) (same for y); there is no top wall.
The LAMMPS box has exactly these x and y planes, the floor as its lower z
bound, and its upper z bound 10 % of the bed height above the highest top
(the z boundary is shrink-wrapped above with `fm`, so nothing is lost).

usage: to_lammps.py packing.csv out.data out_walls.lmp [density]
"""

import sys

DENSITY = 2650.0  # kg/m3, the paper's quartz (Table 2)


def read_packing(path):
    """Rows (x, y, z, r) of a fexdem packing CSV; errors name file and line."""
    spheres = []
    with open(path) as f:
        header = f.readline().strip().split(",")
        if header[:4] != ["x", "y", "z", "r"]:
            sys.exit(f"{path}:1: expected the header x,y,z,r, found {','.join(header)}")
        for number, line in enumerate(f, start=2):
            if not line.strip():
                continue
            fields = line.strip().split(",")
            try:
                x, y, z, r = (float(v) for v in fields[:4])
            except ValueError:
                sys.exit(f"{path}:{number}: expected four numbers x,y,z,r, found {line.strip()!r}")
            if not r > 0.0:
                sys.exit(f"{path}:{number}: radius must be positive, found {r}")
            spheres.append((x, y, z, r))
    if not spheres:
        sys.exit(f"{path}: no spheres")
    return spheres


def wall_planes(spheres):
    """(xlo, xhi, ylo, yhi, zfloor, ztop) of fexdem bench's walls."""
    xlo = min(x - r for x, y, z, r in spheres)
    xhi = max(x + r for x, y, z, r in spheres)
    ylo = min(y - r for x, y, z, r in spheres)
    yhi = max(y + r for x, y, z, r in spheres)
    zfloor = min(0.0, min(z - r for x, y, z, r in spheres))
    ztop = max(z + r for x, y, z, r in spheres)
    return xlo, xhi, ylo, yhi, zfloor, ztop


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    packing, data, walls = sys.argv[1:4]
    density = float(sys.argv[4]) if len(sys.argv) == 5 else DENSITY
    spheres = read_packing(packing)
    xlo, xhi, ylo, yhi, zfloor, ztop = wall_planes(spheres)
    zhi = ztop + 0.1 * (ztop - zfloor)
    with open(data, "w") as f:
        f.write(f"LAMMPS data file from {packing} (fexdem packing, SI units)\n\n")
        f.write(f"{len(spheres)} atoms\n1 atom types\n\n")
        f.write(f"{xlo:.17g} {xhi:.17g} xlo xhi\n")
        f.write(f"{ylo:.17g} {yhi:.17g} ylo yhi\n")
        f.write(f"{zfloor:.17g} {zhi:.17g} zlo zhi\n\n")
        # atom_style sphere: atom-ID atom-type diameter density x y z
        f.write("Atoms # sphere\n\n")
        for k, (x, y, z, r) in enumerate(spheres, start=1):
            f.write(f"{k} 1 {2.0 * r:.17g} {density:.17g} {x:.17g} {y:.17g} {z:.17g}\n")
    with open(walls, "w") as f:
        f.write(f"# wall planes of fexdem bench for {packing}\n")
        for name, value in (("xlo", xlo), ("xhi", xhi), ("ylo", ylo), ("yhi", yhi), ("zfloor", zfloor)):
            f.write(f"variable {name} equal {value:.17g}\n")


if __name__ == "__main__":
    main()
