"""Shows a granula output in ParaView: grains as spheres of their true size, coloured by speed.

Usage: pvpython scripts/paraview_view.py DIR[/granula.xdmf] [--screenshot FILE.png] [--size WxH]
                                          [--count] [--time T]

Opens DIR/granula.xdmf with the Xdmf3ReaderS reader, applies a Glyph filter (spheres scaled by
the 'radius' array with a factor of 2, so the glyph's diameter is the grain's; every point
glyphed) and colours it by the magnitude of 'velocity'.
  (no option)    an interactive window (pvpython with a display)
  --screenshot   renders offscreen at the last time step and saves a PNG, then exits
  --count        prints "grains=N" (the points at the last time step) and exits; no rendering
Exit codes: 0 done, 1 the file could not be read (or no display to render to), 2 bad usage.
Rendering needs a display with Debian's ParaView (built for X): without DISPLAY, use xvfb-run.
"""
import argparse
import os
import sys


def parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("path", help="output directory or its granula.xdmf")
    p.add_argument("--screenshot", metavar="FILE", help="save a PNG (offscreen) and exit")
    p.add_argument("--size", default="1280x800", help="screenshot size WxH (default 1280x800)")
    p.add_argument("--count", action="store_true", help='print "grains=N" for the last time step')
    p.add_argument("--time", type=float, help="time step to show (default: the last)")
    return p.parse_args(argv[1:])


def times_of(reader):
    """The reader's time steps as a list (it gives a list, a float or None)."""
    t = reader.TimestepValues
    if t is None:
        return []
    if isinstance(t, (int, float)):
        return [t]
    return list(t)


def open_output(simple, xdmf):
    """The reader on the last time step (check_paraview.py reads the same way)."""
    reader = simple.Xdmf3ReaderS(FileName=[os.path.abspath(xdmf)])
    times = times_of(reader)
    return reader, times


def glyphs(simple, reader):
    g = simple.Glyph(Input=reader, GlyphType="Sphere")
    g.OrientationArray = ["POINTS", "No orientation array"]
    g.ScaleArray = ["POINTS", "radius"]
    g.ScaleFactor = 2.0  # radius -> diameter (the unit sphere source has diameter 1)
    g.GlyphMode = "All Points"
    g.GlyphType.ThetaResolution = 16
    g.GlyphType.PhiResolution = 12
    return g


def show(simple, source, view):
    display = simple.Show(source, view)
    simple.ColorBy(display, ("POINTS", "velocity", "Magnitude"))
    display.RescaleTransferFunctionToDataRange(True, False)
    display.SetScalarBarVisibility(view, True)
    simple.GetColorTransferFunction("velocity").ApplyPreset("Viridis (matplotlib)", True)
    return display


def can_render():
    """False when this ParaView renders through X and there is no display (it would crash)."""
    if os.environ.get("DISPLAY"):
        return True
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401 - registers the render window factory
    from vtkmodules.vtkRenderingCore import vtkRenderWindow
    return "XOpenGL" not in vtkRenderWindow().GetClassName()


def main(argv):
    args = parse(argv)
    xdmf = args.path
    if os.path.isdir(xdmf):
        xdmf = os.path.join(xdmf, "granula.xdmf")
    if not os.path.isfile(xdmf):
        print("error: no such file: %s" % xdmf, file=sys.stderr)
        return 1
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        print("error: --size %s: expected WxH" % args.size, file=sys.stderr)
        return 2

    from paraview import simple

    try:
        reader, times = open_output(simple, xdmf)
        t = args.time if args.time is not None else (times[-1] if times else None)
        if t is not None:
            reader.UpdatePipeline(time=t)
        else:
            reader.UpdatePipeline()
    except Exception as exc:  # noqa: BLE001 - any failure means "could not read"
        print("error: Xdmf3ReaderS could not read %s: %s" % (xdmf, exc), file=sys.stderr)
        return 1
    if args.count:
        print("grains=%d" % reader.GetDataInformation().GetNumberOfPoints())
        if not args.screenshot:
            return 0

    if not can_render():
        print("error: this ParaView renders through X and DISPLAY is not set: run it with a display, "
              "or under xvfb-run (apt-get install xvfb), or use --count", file=sys.stderr)
        return 1
    view = simple.GetActiveViewOrCreate("RenderView")
    if t is not None:
        view.ViewTime = t
    g = glyphs(simple, reader)
    show(simple, g, view)
    dim3 = "velocity" in reader.PointData.keys() and reader.PointData["velocity"].GetNumberOfComponents() == 3
    view.CameraPosition = [0, 0, 1]
    view.CameraViewUp = [0, 1, 0]
    view.ResetCamera()
    view.Background = [1, 1, 1]
    view.OrientationAxesVisibility = 1 if dim3 else 0
    if args.screenshot:
        simple.SaveScreenshot(args.screenshot, view, ImageResolution=[w, h])
        print("screenshot: %s" % args.screenshot)
        return 0
    simple.Render(view)
    simple.Interact(view)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
