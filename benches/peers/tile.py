#!/usr/bin/env python3
"""Build a large bed from a smaller settled one: tile the settled packing k x k
in the horizontal plane, every other tile mirrored, then remove the highest
spheres until N remain.

Why: settling a bed with `fexdem bench --export` costs ~100,000 steps, i.e.
~40 CPU-minutes for 30,000 spheres, against seconds for the timed run itself.
Inside each tile the packing is the settled one (same porosity, coordination
and contact-force scale). A seam is a former side wall, and the neighbouring
tile is the mirror image, so every sphere that leaned on that wall now meets
its own image: spheres may touch across a seam but never overlap (u + r <= L
in one tile, its image at 2L - u), and by symmetry the seam holds the bed as
a frictionless wall would (a plain translated copy leaves voids against the
seam and the bed slumps). Removing the highest spheres only unloads the bed.
The result is not re-settled: the benchmark starts every code from rest
without contact history on the same file, and reports the coordination.

usage: tile.py small_packing.csv N out.csv
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from to_lammps import read_packing, wall_planes  # noqa: E402


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    source, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    spheres = read_packing(source)
    k = math.ceil(math.sqrt(n / len(spheres)))
    xlo, xhi, ylo, yhi, _, _ = wall_planes(spheres)
    lx, ly = xhi - xlo, yhi - ylo
    def fold(u, length, tile):
        """Coordinate u in [0, length] of a sphere placed in tile number `tile`."""
        return tile * length + u if tile % 2 == 0 else (tile + 1) * length - u

    tiled = [(xlo + fold(x - xlo, lx, a), ylo + fold(y - ylo, ly, b), z, r)
             for a in range(k) for b in range(k) for x, y, z, r in spheres]
    # Keep the n spheres with the lowest tops, in the tiled order (tile by
    # tile, each in the order of the source file).
    if n > len(tiled):
        sys.exit(f"tile.py: {n} spheres wanted, {k}x{k} tiles hold only {len(tiled)}")
    lowest = sorted(range(len(tiled)), key=lambda i: (tiled[i][2] + tiled[i][3], i))[:n]
    kept = [tiled[i] for i in sorted(lowest)]
    with open(out, "w") as f:
        f.write("x,y,z,r\n")
        for x, y, z, r in kept:
            f.write(f"{x!r},{y!r},{z!r},{r!r}\n")
    print(f"tile.py: {len(spheres)} spheres of {source} tiled {k}x{k} (mirrored), kept the lowest {n} -> {out}")


if __name__ == "__main__":
    main()
