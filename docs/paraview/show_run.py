"""Open a fexdem run directory in ParaView and save a picture of it.

    pvbatch docs/paraview/show_run.py RUN_DIR [OUT.png]
    (headless machine: xvfb-run -a pvbatch docs/paraview/show_run.py RUN_DIR)
    or, in the ParaView GUI: View > Python Shell > Run Script (set RUN_DIR).

It shows, at the last time step:
  * when RUN_DIR/vtk/particles.pvd exists: the particles as ellipsoids
    (Tensor Glyph of the `orientation` tensor, coloured by |force|), the
    force chains (RUN_DIR/vtk/contacts.pvd as tubes whose radius and colour
    follow `normal_force`) and the walls (translucent); without a mesh the
    particles are on the left and the force chains on the right, seen from
    the same camera (the particles would hide the chains);
  * when RUN_DIR/mesh.pvd exists: the finite-element mesh coloured by the
    mean stress `p` (cell data), with its edges (on the right, the DEM view
    then holds particles and chains together).
The picture goes to OUT.png (default RUN_DIR/overview.png).
Tested with ParaView 5.11 (Debian `paraview`, `python3-paraview`).
"""
import os
import sys

from paraview.simple import (
    AssignViewToLayout,
    Calculator,
    ColorBy,
    CreateLayout,
    CreateView,
    GetAnimationScene,
    GetColorTransferFunction,
    GetScalarBar,
    PVDReader,
    Render,
    SaveScreenshot,
    Show,
    TensorGlyph,
    Tube,
)


def last_time(reader):
    times = reader.TimestepValues
    try:
        values = [float(t) for t in times]
    except TypeError:  # a single time step is reported as a number
        values = [float(times)] if times is not None else []
    return values[-1] if values else 0.0


# Colour bars to style once the time is set (ranges are those of that time).
BARS = []


def style_bar(view, shown, array, title, preset, x):
    """Colour map `preset` for `array`, with a black-text bar at x (0..1)."""
    shown.RescaleTransferFunctionToDataRange(False, False)  # range of the shown time only
    lut = GetColorTransferFunction(array)
    lut.ApplyPreset(preset, True)
    shown.SetScalarBarVisibility(view, True)
    bar = GetScalarBar(lut, view)
    bar.Title = title
    bar.ComponentTitle = ""
    bar.TitleColor = [0.0, 0.0, 0.0]
    bar.LabelColor = [0.0, 0.0, 0.0]
    bar.WindowLocation = "Any Location"
    bar.Position = [x, 0.1]
    bar.ScalarBarLength = 0.33
    bar.HorizontalTitle = 1
    bar.TitleFontSize = 14
    bar.LabelFontSize = 12
    bar.RangeLabelFormat = "%-#.2e"


def show_particles(view, vtk_dir):
    particles = PVDReader(FileName=os.path.join(vtk_dir, "particles.pvd"))
    # vtkTensorGlyph colours by one scalar component only: make |force| first.
    magnitude = Calculator(
        Input=particles, ResultArrayName="force_magnitude", Function="mag(force)"
    )
    # Each particle's `orientation` tensor has the body axes scaled by the
    # semi-axes as columns: with Extract Eigenvalues off, the glyph's axes are
    # those columns; the sphere glyph has radius 0.5, hence scale factor 2.
    glyph = TensorGlyph(Input=magnitude, GlyphType="Sphere")
    glyph.Tensors = ["POINTS", "orientation"]
    glyph.Scalars = ["POINTS", "force_magnitude"]
    glyph.ColorGlyphs = 1
    glyph.ExtractEigenvalues = 0
    glyph.ScaleFactor = 2.0
    glyph.GlyphType.ThetaResolution = 24
    glyph.GlyphType.PhiResolution = 16
    shown = Show(glyph, view)
    ColorBy(shown, ("POINTS", "force_magnitude"))
    BARS.append((view, shown, "force_magnitude", "|force| (N)", "Viridis (matplotlib)", 0.02))
    return last_time(particles)


def show_chains(view, vtk_dir, x):
    """Force chains: contact lines as tubes, radius and colour by f_n."""
    contacts_file = os.path.join(vtk_dir, "contacts.pvd")
    if not os.path.exists(contacts_file):
        return 0.0
    contacts = PVDReader(FileName=contacts_file)
    tubes = Tube(Input=contacts)
    tubes.Scalars = ["POINTS", "normal_force"]
    tubes.VaryRadius = "By Scalar"
    tubes.Radius = 1e-4
    tubes.RadiusFactor = 4.0
    tubes.NumberofSides = 8
    chains = Show(tubes, view)
    ColorBy(chains, ("POINTS", "normal_force"))
    BARS.append((view, chains, "normal_force", "f_n (N)", "Cool to Warm", x))
    return last_time(contacts)


def show_walls(view, vtk_dir):
    walls_file = os.path.join(vtk_dir, "walls.pvd")
    if os.path.exists(walls_file):
        walls = Show(PVDReader(FileName=walls_file), view)
        ColorBy(walls, ("POINTS", None))
        walls.Opacity = 0.25
        walls.DiffuseColor = [0.6, 0.6, 0.7]


def show_dem(view, vtk_dir):
    """Particles, force chains and walls in one view."""
    time = show_particles(view, vtk_dir)
    show_chains(view, vtk_dir, 0.80)
    show_walls(view, vtk_dir)
    return time


def show_particles_only(view, vtk_dir):
    show_walls(view, vtk_dir)
    return show_particles(view, vtk_dir)


def show_chains_only(view, vtk_dir):
    show_walls(view, vtk_dir)
    return show_chains(view, vtk_dir, 0.02)


def show_mesh(view, mesh_file):
    mesh = PVDReader(FileName=mesh_file)
    shown = Show(mesh, view)
    shown.SetRepresentationType("Surface With Edges")
    ColorBy(shown, ("CELLS", "p"))
    BARS.append((view, shown, "p", "p (Pa)", "Cool to Warm", 0.78))
    return last_time(mesh)


def main():
    if len(sys.argv) < 2:
        sys.exit("usage: pvbatch show_run.py RUN_DIR [OUT.png]")
    run = sys.argv[1]
    out = sys.argv[2] if len(sys.argv) > 2 else os.path.join(run, "overview.png")
    vtk_dir = os.path.join(run, "vtk")
    mesh_file = os.path.join(run, "mesh.pvd")
    has_dem = os.path.exists(os.path.join(vtk_dir, "particles.pvd"))
    has_mesh = os.path.exists(mesh_file)
    panels = []
    if has_dem and has_mesh:
        panels = [(show_dem, vtk_dir), (show_mesh, mesh_file)]
    elif has_dem:
        # The particles hide the chains inside the packing: two views.
        panels = [(show_particles_only, vtk_dir), (show_chains_only, vtk_dir)]
    elif has_mesh:
        panels = [(show_mesh, mesh_file)]
    if not panels:
        sys.exit(f"{run}: neither vtk/particles.pvd nor mesh.pvd found")

    layout = CreateLayout("fexdem run")
    if len(panels) == 2:
        layout.SplitHorizontal(0, 0.5)
    views = []
    times = []
    for k, (show, source) in enumerate(panels):
        view = CreateView("RenderView")
        view.OrientationAxesVisibility = 1
        view.Background = [1.0, 1.0, 1.0]
        view.UseColorPaletteForBackground = 0
        AssignViewToLayout(view=view, layout=layout, hint=k + 1 if len(panels) == 2 else 0)
        times.append(show(view, source))
        views.append(view)
    scene = GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    scene.AnimationTime = max(times)
    # Frame the last time step (the particles of a deposition start higher).
    for view in views:
        view.CameraPosition = [1.0, -2.0, 1.2]
        view.CameraFocalPoint = [0.0, 0.0, 0.0]
        view.CameraViewUp = [0.0, 0.0, 1.0]
        view.ResetCamera()
        view.GetActiveCamera().Dolly(0.85)
    for bar in BARS:
        style_bar(*bar)
    Render()
    SaveScreenshot(out, layout, ImageResolution=[1600, 800])
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
