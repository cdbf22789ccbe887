"""Checks that ParaView can read a granula XDMF file.

Usage: pvpython scripts/check_paraview.py DIR/granula.xdmf [--reader Xdmf3ReaderS|Xdmf3ReaderT|XDMFReader]

Opens the file, updates the pipeline at the last time step and prints
  points=N timesteps=T arrays=[name:components, ...]
Exits 1 when the file cannot be read (a reader error, an exception, or a missing file),
2 on bad usage. Needs no display (no rendering is done).
"""
import argparse
import os
import sys


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("xdmf", help="path to granula.xdmf")
    parser.add_argument("--reader", default="Xdmf3ReaderS",
                        choices=["Xdmf3ReaderS", "Xdmf3ReaderT", "XDMFReader"])
    args = parser.parse_args(argv[1:])
    if not os.path.isfile(args.xdmf):
        print("error: no such file: %s" % args.xdmf, file=sys.stderr)
        return 1

    from paraview import simple
    from vtkmodules.vtkCommonCore import vtkOutputWindow, vtkStringOutputWindow

    # Capture VTK error/warning messages while reading: readers report failures there, not by
    # raising. pvpython also routes print() through the output window, so restore it after.
    previous = vtkOutputWindow.GetInstance()
    messages = vtkStringOutputWindow()
    vtkOutputWindow.SetInstance(messages)
    try:
        path = os.path.abspath(args.xdmf)
        if args.reader == "XDMFReader":  # the XDMF 2 reader names its property FileNames
            reader = simple.XDMFReader(FileNames=[path])
        else:
            reader = getattr(simple, args.reader)(FileName=[path])
        times = reader.TimestepValues  # a list, a single float, or None
        if times is None:
            times = []
        elif isinstance(times, (int, float)):
            times = [times]
        else:
            times = list(times)
        if times:
            reader.UpdatePipeline(time=times[-1])
        else:
            reader.UpdatePipeline()
        info = reader.GetDataInformation()
        points = info.GetNumberOfPoints()
        arrays = ["%s:%d" % (name, reader.PointData[name].GetNumberOfComponents())
                  for name in reader.PointData.keys()]
    except Exception as exc:  # noqa: BLE001 - any failure means "could not read"
        vtkOutputWindow.SetInstance(previous)
        print("error: %s could not read %s: %s" % (args.reader, args.xdmf, exc), file=sys.stderr)
        return 1

    vtkOutputWindow.SetInstance(previous)
    log = messages.GetOutput()
    print("points=%d timesteps=%d arrays=[%s]" % (points, len(times), ", ".join(arrays)))
    if "ERROR" in log:
        print("error: %s reported:\n%s" % (args.reader, log.strip()), file=sys.stderr)
        return 1
    if log.strip():
        print("warnings:\n%s" % log.strip(), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
