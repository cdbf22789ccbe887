"""Force chains in ParaView: a granula output's contacts (DIR/contacts.xdmf, written when the case
has [output] contacts) as lines between the grains' centres, coloured and widened by the normal
force, over the grains (DIR/granula.xdmf) drawn as grey spheres of their size.

Usage: pvpython scripts/paraview_contacts.py DIR [--png FILE.png] [--size WxH] [--count] [--time T]
  --png     renders offscreen at the last (or the given) time step and saves a PNG, then exits
  --count   prints "contacts=N" (the lines at that time step) and exits; no rendering
  (none)    an interactive window
Exit codes: 0 done, 1 the files could not be read (or no display to render to), 2 bad usage.
Rendering needs a display with Debian's ParaView (built for X): without one, e.g.
  xvfb-run -a pvbatch --force-offscreen-rendering scripts/paraview_contacts.py DIR --png FILE
"""
import argparse
import os
import sys


def parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir", help="the output directory")
    p.add_argument("--png", metavar="FILE", help="save a PNG (offscreen) and exit")
    p.add_argument("--size", default="1200x1200", help="image size WxH (default 1200x1200)")
    p.add_argument("--count", action="store_true", help='print "contacts=N" and exit')
    p.add_argument("--time", type=float, help="time step to show (default: the last)")
    return p.parse_args(argv[1:])


def main(argv):
    args = parse(argv)
    xdmf = os.path.join(args.dir, "contacts.xdmf")
    if not os.path.isfile(xdmf):
        print(f"paraview_contacts: {xdmf} not found (run the case with [output] contacts = true)",
              file=sys.stderr)
        return 1
    try:
        import paraview.simple as simple
    except ImportError:
        print("paraview_contacts: run me with pvpython (Debian: python3-paraview)", file=sys.stderr)
        return 2
    chains = simple.Xdmf3ReaderS(FileName=[os.path.abspath(xdmf)])
    times = chains.TimestepValues
    times = [] if times is None else ([times] if isinstance(times, (int, float)) else list(times))
    t = args.time if args.time is not None else (times[-1] if times else 0.0)
    chains.UpdatePipeline(t)
    n = chains.GetDataInformation().GetNumberOfCells()
    if args.count:
        print(f"contacts={n}")
        return 0
    view = simple.GetActiveViewOrCreate("RenderView")
    view.ViewTime = t
    w, h = (int(x) for x in args.size.split("x"))
    view.ViewSize = [w, h]
    if hasattr(view, "UseColorPaletteForBackground"):
        view.UseColorPaletteForBackground = 0
    view.Background = [1, 1, 1]
    view.OrientationAxesVisibility = 0
    grains_xdmf = os.path.join(args.dir, "granula.xdmf")
    if os.path.isfile(grains_xdmf):
        grains = simple.Xdmf3ReaderS(FileName=[os.path.abspath(grains_xdmf)])
        g = simple.Glyph(Input=grains, GlyphType="Sphere")
        g.OrientationArray = ["POINTS", "No orientation array"]
        g.ScaleArray = ["POINTS", "radius"]
        g.ScaleFactor = 2.0
        g.GlyphMode = "All Points"
        gd = simple.Show(g, view)
        simple.ColorBy(gd, None)
        gd.AmbientColor = gd.DiffuseColor = [0.85, 0.85, 0.85]
        gd.Opacity = 0.6
    # Lines as tubes whose radius grows with the normal force (largest: 0.6 of the mean radius).
    cd = simple.ExtractSurface(Input=simple.CellDatatoPointData(Input=chains))  # (Tube needs polydata)
    rng = chains.CellData["normal_force"].GetRange()
    tube = simple.Tube(Input=cd)
    tube.Scalars = ["POINTS", "normal_force"]
    tube.VaryRadius = "By Scalar"
    tube.Radius = 2e-4
    tube.RadiusFactor = 8.0
    td = simple.Show(tube, view)
    simple.ColorBy(td, ("POINTS", "normal_force"))
    lut = simple.GetColorTransferFunction("normal_force")
    lut.ApplyPreset("Inferno (matplotlib)", True)
    lut.RescaleTransferFunction(0.0, max(rng[1], 1e-300))
    td.SetScalarBarVisibility(view, True)
    bar = simple.GetScalarBar(lut, view)
    bar.Title = "normal force (N)"
    bar.TitleColor = bar.LabelColor = [0, 0, 0]
    simple.ResetCamera(view)
    if args.png:
        simple.SaveScreenshot(args.png, view, ImageResolution=[w, h])
        print(f"contacts={n} at t={t:g} s -> {args.png}")
        return 0
    simple.Interact(view)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
