// view.py: the run in ParaView, with the run's numbers written into it.
#include "io/output.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <string>

namespace sph::io {

namespace {

// A Python string literal.
std::string py(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') { out += "\\n"; continue; }
    out += c;
  }
  return out + "\"";
}

// The pipeline, the same for every run; the constants above it say which run.
constexpr std::string_view pipeline = R"PY(

def _whole_width(source):
    """A strip reflected across its mirror planes to the whole width; else the source."""
    if MODEL != "strip" or STRIPS < 2:
        return source
    pieces = [source]
    for k in range(1, STRIPS):
        # Strip k is strip k - 1 mirrored across the plane between them, y = k STRIP_WIDTH.
        pieces.append(Reflect(Input=pieces[-1], Plane="Y", Center=k * STRIP_WIDTH, CopyInput=0))
    return AppendDatasets(Input=pieces)


def _inside_strip(source):
    """A strip's boundary between its mirror planes: the virtual particles beyond them (the
    floor under a mirror, a structure's mirror copy) are what the reflections make again."""
    if MODEL != "strip":
        return source
    y = Calculator(Input=source, ResultArrayName="y_flume", Function="coordsY")
    inside = Threshold(Input=y, Scalars=["POINTS", "y_flume"], LowerThreshold=0.0,
                       UpperThreshold=STRIP_WIDTH, ThresholdMethod="Between")
    return inside


def _global(source):
    """From the flume-aligned frame (x down the slope, z normal to the bed) to the global one
    (x horizontal, z up): a rotation by ROTATION_Y_DEG about y."""
    t = Transform(Input=source)
    t.Transform = "Transform"
    t.Transform.Rotate = [0.0, ROTATION_Y_DEG, 0.0]
    return t


def pipeline(folder=HERE):
    """The readers and the filters: {"flow_reader", "flow", "boundary_reader", "boundary"}
    (the boundary ones None when the run folder has no boundary.xdmf)."""
    out = {"flow_reader": Xdmf3ReaderS(FileName=[os.path.join(folder, "particles.xdmf")])}
    out["flow"] = _global(_whole_width(out["flow_reader"]))
    out["boundary_reader"] = out["boundary"] = None
    path = os.path.join(folder, "boundary.xdmf")
    if os.path.exists(path):
        out["boundary_reader"] = Xdmf3ReaderS(FileName=[path])
        out["boundary"] = _global(_whole_width(_inside_strip(out["boundary_reader"])))
    return out


# Colours of the boundary's parts: the floor and walls grey, the structures in turn.
_STRUCTURE_COLOURS = [[0.85, 0.85, 0.85], [0.6, 0.6, 0.6], [0.12, 0.47, 0.71], [0.84, 0.15, 0.16],
                      [0.17, 0.63, 0.17], [0.58, 0.40, 0.74], [0.55, 0.34, 0.29], [0.89, 0.47, 0.76]]


def show(p, view=None, time=None):
    """Shows the flow coloured by speed and the boundary by structure, at `time` (default: the
    last snapshot), in `view` (default: the active render view)."""
    view = view or GetActiveViewOrCreate("RenderView")
    times = p["flow_reader"].TimestepValues
    times = list(times) if hasattr(times, "__len__") else [times]
    scene = GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    scene.AnimationTime = times[-1] if time is None else time
    if p["boundary"] is not None:
        b = Show(p["boundary"], view)
        b.SetRepresentationType("Points")
        b.PointSize = 2
        ColorBy(b, ("POINTS", "structure"))
        lut = GetColorTransferFunction("structure")
        lut.InterpretValuesAsCategories = 1
        lut.Annotations = [v for k, name in enumerate(STRUCTURES) for v in (str(k), name)]
        lut.IndexedColors = [c for k in range(len(STRUCTURES))
                             for c in _STRUCTURE_COLOURS[k if k < 2 else 2 + (k - 2) % 6]]
        bar = GetScalarBar(lut, view)
        _legend(bar, "structure", [0.89, 0.05])
        bar.Visibility = 1 if len(STRUCTURES) > 2 else 0  # a legend of structures, not of the floor alone
    f = Show(p["flow"], view)
    f.SetRepresentationType("Points")
    f.PointSize = 3
    ColorBy(f, ("POINTS", "speed"))
    speed = GetColorTransferFunction("speed")
    speed.ApplyPreset("Turbo", True)
    f.RescaleTransferFunctionToDataRange(False, True)
    f.SetScalarBarVisibility(view, True)
    _legend(GetScalarBar(speed, view), "speed (m/s)", [0.89, 0.55])
    view.OrientationAxesVisibility = 1
    Render(view)  # the first render resets the camera: before it is placed
    # From the side (-y) and above, the slope descending to the right; a 2D run edge-on.
    view.CameraFocalPoint = [0.0, 0.0, 0.0]
    view.CameraPosition = [0.0, -1.0, 0.0] if MODEL == "2d" else [-0.25, -1.0, 0.9]
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.ResetCamera()
    view.GetActiveCamera().Dolly(1.8)
    Render(view)
    return view


def _legend(bar, title, position):
    bar.Title = title
    bar.ComponentTitle = ""
    bar.WindowLocation = "Any Location"
    bar.Position = position
    bar.ScalarBarLength = 0.4
    bar.TitleFontSize = 14
    bar.LabelFontSize = 12


def main(argv):
    p = pipeline()
    view = GetActiveViewOrCreate("RenderView")
    view.ViewSize = [1200, 600]
    show(p, view)
    if "--png" in argv:
        SaveScreenshot(argv[argv.index("--png") + 1], view, ImageResolution=[1200, 600])
    elif not paraview.fromGUI:
        Interact(view)


# pvpython and pvbatch run this as __main__; in the GUI (Run Script) paraview.fromGUI is set.
if __name__ == "__main__" or paraview.fromGUI:
    main(sys.argv[1:] if hasattr(sys, "argv") else [])
)PY";

}  // namespace

void write_view_script(const std::string& dir, const ViewSettings& v) {
  std::string out;
  out += fmt::format("# The run of scene {} in ParaView, written by sph beside particles.xdmf:\n", v.scene);
  out += "#   pvpython view.py                   a window on the last snapshot (q closes it)\n";
  out += "#   pvbatch view.py --png view.png     a picture of it\n";
  out += "#   ParaView: View > Python Shell > Run Script, this file\n";
  out += "# The flow (particles.xdmf) is coloured by speed, the floor, walls and structures\n";
  out += "# (boundary.xdmf) by structure; the run writes both in the flume-aligned frame, shown here\n";
  out += "# rotated into the global one. A strip run is reflected to the whole width.\n";
  out += "import os\nimport sys\n\nimport paraview\nfrom paraview.simple import *\n\n";
  out += fmt::format("SCENE = {}\n", py(v.scene));
  out += fmt::format("MODEL = {}  # summary model.kind (or \"tank\")\n", py(v.model));
  out += fmt::format("STRIPS = {}  # a strip is 1/STRIPS of the width, between mirror planes y = 0 and "
                     "y = STRIP_WIDTH\n", v.strips);
  out += fmt::format("STRIP_WIDTH = {}  # m\n", v.strip_width);
  out += fmt::format("ROTATION_Y_DEG = {}  # the slope: flume-aligned frame -> global frame\n",
                     v.rotation_y_deg);
  out += "STRUCTURES = [";
  for (std::size_t k = 0; k < v.names.size(); ++k) out += (k ? ", " : "") + py(v.names[k]);
  out += "]  # boundary.h5 /structure: index -> name\n";
  out += "HERE = os.path.dirname(os.path.abspath(__file__)) if \"__file__\" in globals() else os.getcwd()\n";
  out += pipeline;
  write_text_file((std::filesystem::path(dir) / "view.py").string(), out);
}

}  // namespace sph::io
