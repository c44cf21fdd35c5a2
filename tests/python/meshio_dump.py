#!/usr/bin/env python3
"""Read a .vtu with meshio (PyPI `meshio`) and print what it sees as JSON.

Used by tests/io_vtk.rs as a second, independent reader of the mesh files.

    python3 tests/python/meshio_dump.py FILE.vtu
"""
import json
import sys

try:
    import meshio
except ImportError as e:
    sys.exit(f"meshio missing ({e}); install it with `pip install meshio`")


def shape_of(values):
    return [int(n) for n in values.shape]


def main():
    mesh = meshio.read(sys.argv[1])
    out = {
        "points": [[float(x) for x in p] for p in mesh.points],
        "cells": [{"type": block.type, "connectivity": block.data.tolist()}
                  for block in mesh.cells],
        "point_data": {name: {"shape": shape_of(v), "values": v.ravel().tolist()}
                       for name, v in mesh.point_data.items()},
        "cell_data": {name: [{"shape": shape_of(v), "values": v.ravel().tolist()}
                             for v in blocks]
                      for name, blocks in mesh.cell_data.items()},
    }
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
