# pvbatch paraview_view.py RUN PNG: loads RUN/view.py's pipeline, saves a picture of the last
# snapshot to PNG and checks what ParaView sees. Exit 0 when every check holds, 1 otherwise.
import importlib.util
import math
import os
import sys

from paraview import servermanager
from paraview.simple import *
from vtkmodules.vtkIOImage import vtkPNGReader

run, png = sys.argv[1], sys.argv[2]
spec = importlib.util.spec_from_file_location("view", run + "/view.py")
view_py = importlib.util.module_from_spec(spec)
spec.loader.exec_module(view_py)  # as a module: builds nothing until asked

failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what)
    if not ok:
        failures.append(what)


p = view_py.pipeline(run)
view = GetActiveViewOrCreate("RenderView")
view.ViewSize = [800, 400]
view_py.show(p, view)
SaveScreenshot(png, view, ImageResolution=[800, 400])
t = p["flow_reader"].TimestepValues[-1]

# Both datasets carry their arrays, after every filter of the pipeline.
for name, source, arrays in [("flow", p["flow"], ["speed", "id", "velocity"]),
                             ("boundary", p["boundary"], ["structure"])]:
    check(source is not None, name + ": in the pipeline")
    if source is None:
        continue
    source.UpdatePipeline(t)
    have = source.PointData.keys()
    for a in arrays:
        check(a in have, "%s: point array %s (has %s)" % (name, a, ", ".join(have)))

# speed is |velocity| in the file ParaView reads.
flow = servermanager.Fetch(p["flow_reader"])
n = flow.GetNumberOfPoints()
check(n > 0, "flow: %d particles at t = %g s" % (n, t))
if n:
    v, s = flow.GetPointData().GetArray("velocity"), flow.GetPointData().GetArray("speed")
    if v is not None and s is not None:
        worst = max(abs(s.GetValue(i) - math.sqrt(sum(c * c for c in v.GetTuple3(i)))) for i in range(n))
        check(worst < 1e-12, "flow: speed = |velocity| (worst difference %g m/s)" % worst)

# The rotation into the global frame: point 0 of the flow at (x, y, z) in the flume-aligned
# frame is at (x cos a + z sin a, y, -x sin a + z cos a), a the slope.
a = math.radians(view_py.ROTATION_Y_DEG)
shown = servermanager.Fetch(p["flow"])
x, y, z = flow.GetPoint(0)
X, Y, Z = shown.GetPoint(0)
expected = (x * math.cos(a) + z * math.sin(a), y, -x * math.sin(a) + z * math.cos(a))
check(max(abs(u - w) for u, w in zip((X, Y, Z), expected)) < 1e-9,
      "flow: point 0 (%g, %g, %g) shown at (%g, %g, %g), rotated by %g deg about y" % (x, y, z, X, Y, Z,
                                                                                      view_py.ROTATION_Y_DEG))

# A strip is reflected to the whole width: the boundary then spans STRIPS strip widths across.
if p["boundary"] is not None:
    b = servermanager.Fetch(p["boundary"])
    lo, hi = b.GetBounds()[2:4]
    if view_py.MODEL == "strip":
        width = view_py.STRIPS * view_py.STRIP_WIDTH
        check(abs(lo) < view_py.STRIP_WIDTH / 2 and abs(hi - width) < view_py.STRIP_WIDTH / 2,
              "boundary: across y in [%g, %g], the whole width %g m from %d strips" % (lo, hi, width,
                                                                                     view_py.STRIPS))
    names = set(int(b.GetPointData().GetArray("structure").GetValue(i)) for i in range(b.GetNumberOfPoints()))
    check(all(0 <= k < len(view_py.STRUCTURES) for k in names) and len(names) >= 3,
          "boundary: structure indices %s name the floor and the structures" % sorted(names))

# The picture is not a single colour: the number of distinct pixel colours.
reader = vtkPNGReader()
reader.SetFileName(png)
reader.Update()
image = reader.GetOutput()
pixels = image.GetPointData().GetScalars()
colours = set(pixels.GetTuple(i) for i in range(pixels.GetNumberOfTuples()))
dims = image.GetDimensions()
check(dims[0] == 800 and dims[1] == 400, "picture: %d x %d pixels" % (dims[0], dims[1]))
check(len(colours) >= 50, "picture: %d distinct colours" % len(colours))

print("%d checks failed" % len(failures) if failures else "every check holds")
sys.stdout.flush()
# Without ParaView's teardown: on Xvfb it ends in a GLXBadContext error that sets the exit code.
os._exit(1 if failures else 0)
