#!/usr/bin/python3
"""Read VTK XML files with the real VTK library and print what it sees as JSON.

Used by tests/io_vtk.rs. Run with Debian's system python, which has
python3-vtk9 (`apt-get install python3-vtk9`); the pyenv python does not.

    /usr/bin/python3 tests/python/vtk_dump.py FILE.vtp|FILE.vtu|FILE.pvd ...

For every dataset: number of points and cells, cell types, point
coordinates, every point/cell data array (type, components, values). Extra
checks that need VTK's own algorithms:
  * `glyph_bounds`: for a .vtp with a 9-component `orientation` array, the
    bounds of each particle's vtkTensorGlyph (sphere source of radius 0.5,
    Extract Eigenvalues off, scale factor 2), i.e. what ParaView draws;
  * `edge_midpoint_error`: for quadratic cells, the largest distance between
    the middle node of each of the cell's edges as VTK defines them and the
    midpoint of that edge's two corner nodes.
A .pvd is parsed with VTK's XML parser (vtkXMLDataParser, as ParaView's PVD
reader does) and every dataset it lists is read.
Exits non-zero with a message on any read error.
"""
import json
import os
import sys

try:
    from vtkmodules.vtkCommonCore import vtkDataArray
    from vtkmodules.vtkFiltersCore import vtkTensorGlyph
    from vtkmodules.vtkFiltersSources import vtkSphereSource
    from vtkmodules.vtkIOXML import (
        vtkXMLPolyDataReader,
        vtkXMLUnstructuredGridReader,
    )
    from vtkmodules.vtkIOXMLParser import vtkXMLDataParser
    from vtkmodules.vtkCommonDataModel import vtkGenericCell
except ImportError as e:
    sys.exit(f"VTK python bindings missing ({e}); install Debian's python3-vtk9 "
             "and run with /usr/bin/python3")


def array_info(arr):
    n = arr.GetNumberOfTuples()
    c = arr.GetNumberOfComponents()
    values = [arr.GetComponent(i, k) for i in range(n) for k in range(c)]
    return {"type": arr.GetDataTypeAsString(), "components": c, "tuples": n,
            "values": values}


def attributes(data):
    return {data.GetArrayName(i): array_info(data.GetArray(i))
            for i in range(data.GetNumberOfArrays())}


def glyph_bounds(poly):
    """Per-particle bounds of the tensor glyphs ParaView would draw."""
    sphere = vtkSphereSource()
    sphere.SetRadius(0.5)
    sphere.SetThetaResolution(8)
    sphere.SetPhiResolution(9)
    sphere.Update()
    per_glyph = sphere.GetOutput().GetNumberOfPoints()
    glyph = vtkTensorGlyph()
    glyph.SetInputData(poly)
    glyph.SetSourceConnection(sphere.GetOutputPort())
    glyph.SetInputArrayToProcess(0, 0, 0, 0, "orientation")
    glyph.ExtractEigenvaluesOff()
    glyph.SetScaleFactor(2.0)
    glyph.ClampScalingOff()
    glyph.Update()
    out = glyph.GetOutput()
    bounds = []
    for p in range(poly.GetNumberOfPoints()):
        pts = [out.GetPoint(p * per_glyph + j) for j in range(per_glyph)]
        b = []
        for k in range(3):
            b += [min(q[k] for q in pts), max(q[k] for q in pts)]
        bounds.append(b)
    return bounds


def edge_midpoint_error(ds):
    """Largest |mid node - (corner a + corner b)/2| over edges of quadratic cells."""
    worst = 0.0
    cell = vtkGenericCell()
    for c in range(ds.GetNumberOfCells()):
        ds.GetCell(c, cell)
        if cell.IsLinear():
            continue
        for e in range(cell.GetNumberOfEdges()):
            edge = cell.GetEdge(e)  # vtkQuadraticEdge: corner, corner, middle
            a, b, m = (edge.GetPoints().GetPoint(i) for i in range(3))
            d = sum((m[k] - 0.5 * (a[k] + b[k])) ** 2 for k in range(3)) ** 0.5
            worst = max(worst, d)
    return worst


def dump_dataset(path):
    if path.endswith(".vtp"):
        reader = vtkXMLPolyDataReader()
    elif path.endswith(".vtu"):
        reader = vtkXMLUnstructuredGridReader()
    else:
        sys.exit(f"{path}: unknown extension")
    reader.SetFileName(path)
    reader.Update()
    if reader.GetErrorCode() != 0:
        sys.exit(f"{path}: VTK reader error code {reader.GetErrorCode()}")
    ds = reader.GetOutput()
    info = {
        "points": ds.GetNumberOfPoints(),
        "cells": ds.GetNumberOfCells(),
        "cell_types": [ds.GetCellType(i) for i in range(ds.GetNumberOfCells())],
        "cell_sizes": [ds.GetCell(i).GetNumberOfPoints() for i in range(ds.GetNumberOfCells())],
        "coordinates": [list(ds.GetPoint(i)) for i in range(ds.GetNumberOfPoints())],
        "point_data": attributes(ds.GetPointData()),
        "cell_data": attributes(ds.GetCellData()),
    }
    if path.endswith(".vtp"):
        info["verts"] = ds.GetNumberOfVerts()
        info["lines"] = ds.GetNumberOfLines()
        info["polys"] = ds.GetNumberOfPolys()
        arr = ds.GetPointData().GetArray("orientation")
        if arr is not None and arr.GetNumberOfComponents() == 9:
            info["glyph_bounds"] = glyph_bounds(ds)
    else:
        info["edge_midpoint_error"] = edge_midpoint_error(ds)
    return info


def dump_pvd(path):
    parser = vtkXMLDataParser()
    parser.SetFileName(path)
    if not parser.Parse():
        sys.exit(f"{path}: VTK XML parser failed")
    root = parser.GetRootElement()
    if root.GetName() != "VTKFile" or root.GetAttribute("type") != "Collection":
        sys.exit(f"{path}: not a VTK Collection file")
    collection = root.FindNestedElementWithName("Collection")
    steps = []
    for i in range(collection.GetNumberOfNestedElements()):
        ds = collection.GetNestedElement(i)
        if ds.GetName() != "DataSet":
            continue
        file = ds.GetAttribute("file")
        full = os.path.join(os.path.dirname(path), file)
        steps.append({"timestep": float(ds.GetAttribute("timestep")),
                      "file": file, "data": dump_dataset(full)})
    return {"steps": steps}


def main():
    out = {}
    for path in sys.argv[1:]:
        out[path] = dump_pvd(path) if path.endswith(".pvd") else dump_dataset(path)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
