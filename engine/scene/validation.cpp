// Reading a scene: each value checked against its schema entry (type, range, choices), then
// the cross-field checks of the geometry, the structures and the probes. Bad input throws
// InputError naming the key, the value and what was expected.
#include "scene/schema.hpp"

#include <fmt/ranges.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <type_traits>

namespace sph {
namespace scene_detail {
namespace {

// ------------------------------------------------------------------------------------------
// Reading.

std::string full_key(std::string_view prefix, std::string_view key) {
  return prefix.empty() ? std::string(key) : fmt::format("{}.{}", prefix, key);
}

std::optional<double> as_number(const toml::node& n) {
  if (const auto* i = n.as_integer()) return static_cast<double>(i->get());
  if (const auto* d = n.as_floating_point()) return d->get();
  return std::nullopt;
}

template <class S>
void read_value(const Context& c, const std::string& key, const toml::node& n, const Field<S>& f,
                double& out) {
  const auto v = as_number(n);
  if (!v || !std::isfinite(*v) || !f.range.contains(*v)) c.fail(key, n, expected_of(f, c.dimension));
  out = *v;
}

template <class S>
void read_value(const Context& c, const std::string& key, const toml::node& n, const Field<S>& f,
                int& out) {
  const auto* i = n.as_integer();
  if (!i || i->get() < std::numeric_limits<int>::min() || i->get() > std::numeric_limits<int>::max() ||
      !f.range.contains(static_cast<double>(i->get())))
    c.fail(key, n, expected_of(f, c.dimension));
  out = static_cast<int>(i->get());
}

template <class S>
void read_value(const Context& c, const std::string& key, const toml::node& n, const Field<S>& f,
                bool& out) {
  const auto* b = n.as_boolean();
  if (!b) c.fail(key, n, expected_of(f, c.dimension));
  out = b->get();
}

template <class S>
void read_value(const Context& c, const std::string& key, const toml::node& n, const Field<S>& f,
                std::string& out) {
  const auto* s = n.as_string();
  if (!s) c.fail(key, n, expected_of(f, c.dimension));
  out = s->get();
}

template <class S>
void read_value(const Context& c, const std::string& key, const toml::node& n, const Field<S>& f,
                Vec3& out) {
  const auto* a = n.as_array();
  if (!a || !(a->size() == 3 || (c.dimension == 2 && a->size() == 2)))
    c.fail(key, n, expected_of(f, c.dimension));
  std::vector<double> v;
  for (const auto& e : *a) {
    const auto x = as_number(e);
    if (!x || !std::isfinite(*x)) c.fail(key, n, expected_of(f, c.dimension));
    v.push_back(*x);
  }
  out = v.size() == 3 ? Vec3{v[0], v[1], v[2]} : Vec3{v[0], 0.0, v[1]};
}

template <class S>
void read_value(const Context& c, const std::string& key, const toml::node& n, const Field<S>& f,
                Numbers& out) {
  const auto* a = n.as_array();
  if (!a || a->empty()) c.fail(key, n, expected_of(f, c.dimension));
  out.clear();
  for (const auto& e : *a) {
    const auto x = as_number(e);
    if (!x || !std::isfinite(*x)) c.fail(key, n, expected_of(f, c.dimension));
    out.push_back(*x);
  }
}

template <class S, class E>
  requires std::is_enum_v<E>
void read_value(const Context& c, const std::string& key, const toml::node& n, const Field<S>& f,
                E& out) {
  if (const auto* s = n.as_string())
    for (const auto& ch : f.choices)
      if (ch.text == s->get()) {
        out = static_cast<E>(ch.value);
        return;
      }
  c.fail(key, n, expected_of(f, c.dimension));
}

// Reads one table into `out`: unknown keys first, then each field in schema order.
template <class S>
void read_fields(const Context& c, const toml::table& table, const std::string& prefix,
                 const SectionInfo& section, std::span<const Field<S>> fields, S& out) {
  for (auto&& [k, v] : table)
    if (std::find(section.keys.begin(), section.keys.end(), k.str()) == section.keys.end())
      c.fail(full_key(prefix, k.str()), v, unknown_key_expected(section, k.str()));
  for (const auto& f : fields) {
    const std::string key = full_key(prefix, f.key);
    const toml::node* n = table.get(f.key);
    if (!n) {
      if (f.required) c.fail(key, "(missing)", expected_of(f, c.dimension));
      continue;
    }
    std::visit([&](auto member) { read_value(c, key, *n, f, out.*member); }, f.member);
  }
}

template <class S>
void read_table(const Context& c, const toml::table& root, std::string_view name,
                std::span<const Field<S>> fields, S& out, bool required) {
  const SectionInfo& section = *find_section(name);
  const toml::node* n = root.get(name);
  if (!n) {
    if (required) c.fail(name, "(missing)", fmt::format("a {} table", section.title()));
    return;
  }
  const toml::table* t = n->as_table();
  if (!t) c.fail(name, *n, fmt::format("a table {}", section.title()));
  read_fields(c, *t, std::string(name), section, fields, out);
}

template <class S>
std::vector<S> read_array(const Context& c, const toml::table& root, std::string_view name,
                          std::span<const Field<S>> fields, bool required) {
  const SectionInfo& section = *find_section(name);
  const std::string at_least_one = fmt::format("at least one {} entry", section.title());
  const toml::node* n = root.get(name);
  if (!n) {
    if (required) c.fail(name, "(missing)", at_least_one);
    return {};
  }
  const toml::array* a = n->as_array();
  if (!a) c.fail(name, *n, fmt::format("an array of tables {}", section.title()));
  if (required && a->empty()) c.fail(name, *n, at_least_one);
  std::vector<S> out(a->size());
  for (std::size_t i = 0; i < a->size(); ++i) {
    const std::string prefix = fmt::format("{}[{}]", name, i);
    const toml::table* t = a->get(i)->as_table();
    if (!t) c.fail(prefix, *a->get(i), fmt::format("a table (a {} entry)", section.title()));
    read_fields(c, *t, prefix, section, fields, out[i]);
  }
  return out;
}

// ------------------------------------------------------------------------------------------
// Cross-field checks: the tank, the blocks in it and the gauges.

constexpr char axis_name[] = {'x', 'y', 'z'};

std::vector<int> used_axes(int dimension) {
  return dimension == 3 ? std::vector<int>{0, 1, 2} : std::vector<int>{0, 2};
}

// A point as the user writes it: [x, z] in 2D, [x, y, z] in 3D.
std::string format_point(const Vec3& p, int dimension) {
  std::vector<std::string> parts;
  for (const int a : used_axes(dimension)) parts.push_back(format_double(p[a]));
  return fmt::format("[{}]", fmt::join(parts, ", "));
}

std::string format_block(const BlockConfig& b, int dimension) {
  return fmt::format("{{min = {}, max = {}}}", format_point(b.min, dimension),
                     format_point(b.max, dimension));
}

void validate_geometry(const Context& c, const Scene& s) {
  const int dim = s.run.dimension;
  const auto axes = used_axes(dim);
  const std::string axes_text = dim == 3 ? "x, y and z" : "x and z";
  const TankConfig& tank = s.tank;
  if (dim == 3 && !(tank.width > 0))
    c.fail("tank.width", format_double(tank.width), "a number > 0 (m) in 3D");
  const Vec3 extent{tank.length, tank.width, tank.height};
  const double dx = s.resolution.dx;

  for (std::size_t i = 0; i < s.blocks.size(); ++i) {
    const BlockConfig& b = s.blocks[i];
    const std::string key = fmt::format("blocks[{}]", i);
    for (const int a : axes)
      if (!(b.min[a] < b.max[a]))
        c.fail(key + ".max", format_point(b.max, dim),
               fmt::format("max > min = {} in {}: the block has zero volume",
                           format_point(b.min, dim), axes_text));
    std::vector<std::string> box;
    for (const int a : axes) box.push_back(fmt::format("[0, {}]", format_bound(extent[a])));
    const std::string inside = fmt::format("a point inside the tank, {} in ({})",
                                           fmt::join(box, " x "), dim == 3 ? "x, y, z" : "x, z");
    for (const int a : axes)
      if (b.min[a] < 0) c.fail(key + ".min", format_point(b.min, dim), inside);
    for (const int a : axes)
      if (b.max[a] > extent[a]) c.fail(key + ".max", format_point(b.max, dim), inside);
    for (const int a : axes) {
      const double w = b.max[a] - b.min[a];
      if (w < 2 * dx * (1 - 1e-9))  // the tolerance forgives rounding in max - min only
        c.fail("resolution.dx", format_double(dx),
               fmt::format("at most {} (m): {} is {} m wide in {}, narrower than 2 particles "
                           "at this dx",
                           format_double(w / 2), key, format_double(w), axis_name[a]));
    }
  }

  for (std::size_t j = 1; j < s.blocks.size(); ++j)
    for (std::size_t i = 0; i < j; ++i) {
      const BlockConfig &bi = s.blocks[i], &bj = s.blocks[j];
      const bool overlap = std::all_of(axes.begin(), axes.end(), [&](int a) {
        return std::min(bi.max[a], bj.max[a]) - std::max(bi.min[a], bj.min[a]) > 1e-9 * dx;
      });
      if (overlap)
        c.fail(fmt::format("blocks[{}]", j), format_block(bj, dim),
               fmt::format("a block that does not overlap blocks[{}] = {}", i,
                           format_block(bi, dim)));
    }

  for (std::size_t i = 0; i < s.gauges.size(); ++i) {
    const GaugeConfig& g = s.gauges[i];
    if (!(g.distance >= 0 && g.distance <= tank.length))
      c.fail(fmt::format("gauges[{}].distance", i), format_double(g.distance),
             fmt::format("a number in [0, {}] (m, inside the tank length)",
                         format_bound(tank.length)));
  }
}

// Probe names become keys in summary.toml: bare and unique within their array.
template <class T>
void validate_names(const Context& c, const std::vector<T>& items, std::string_view array) {
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string& name = items[i].name;
    const std::string key = fmt::format("{}[{}].name", array, i);
    if (name.empty()) c.fail(key, quote(name), "a non-empty name");
    if (!is_bare_key(name))
      c.fail(key, quote(name),
             "a name of letters, digits, '_' and '-' (it becomes a key in summary.toml)");
    for (std::size_t k = 0; k < i; ++k)
      if (items[k].name == name)
        c.fail(key, quote(name), fmt::format("a unique name ({}[{}] has the same name)", array, k));
  }
}

// The largest volume the container holds with a horizontal free surface (global frame) no
// higher than its height at the gate: the surface is z = z_gate + x tan(slope), x <= 0.
double container_capacity(const FlumeConfig& f, const ContainerConfig& c) {
  const double t = std::tan(f.slope * 3.14159265358979323846 / 180.0);
  if (t * c.length <= c.height) return f.width * (c.height * c.length - 0.5 * t * c.length * c.length);
  return f.width * c.height * c.height / (2.0 * t);
}

// A structure's extent along the flume and its name in errors.
struct StructureSpan {
  std::string key;
  double x0, x1, y0, y1, height;
};

void validate_flume(const Context& c, const Scene& s) {
  const FlumeConfig& f = s.flume;
  const double dx = s.resolution.dx, W = f.width;
  if (s.run.dimension == 2 && !s.baffles.empty())
    c.fail("run.dimension", "2",
           "3: baffles break the uniformity across the width (model = \"auto\" picks the "
           "cheapest valid model)");
  if (s.run.dimension == 2 && f.walls != WallKind::free_slip)
    c.fail("run.dimension", "2", fmt::format("3: {} side walls make the flow vary across the width",
                                             f.walls == WallKind::coulomb ? "Coulomb" : "no-slip"));
  const double cap = container_capacity(f, s.container);
  if (s.container.volume > cap * (1 + 1e-12))
    c.fail("container.volume", format_double(s.container.volume),
           fmt::format("at most {:.6g} (m3): a container {} m long and {} m high on a {} deg "
                       "slope holds no more with a horizontal surface (lengthen or heighten it)",
                       cap, format_bound(s.container.length), format_bound(s.container.height),
                       format_bound(f.slope)));
  auto too_thin = [&](const std::string& key, double size, std::string_view what) {
    if (size < 2 * dx * (1 - 1e-9))
      c.fail("resolution.dx", format_double(dx),
             fmt::format("at most {} (m): {} is {} m {}, less than 2 particles at this dx",
                         format_double(size / 2), key, format_double(size), what));
  };
  std::vector<StructureSpan> spans;
  for (std::size_t r = 0; r < s.baffles.size(); ++r) {
    const BaffleRowConfig& b = s.baffles[r];
    const std::string key = fmt::format("baffles[{}]", r);
    if (b.distance + b.thickness > f.length * (1 + 1e-12))
      c.fail(key + ".distance", format_double(b.distance),
             fmt::format("a number in [0, {}] (m): the row must end on the flume, which is {} m "
                         "long", format_double(f.length - b.thickness), format_bound(f.length)));
    if (b.height > f.wall_height)
      c.fail(key + ".height", format_double(b.height),
             fmt::format("at most the wall height {} (m)", format_bound(f.wall_height)));
    if (b.width > W)
      c.fail(key + ".width", format_double(b.width),
             fmt::format("at most the flume width {} (m)", format_bound(W)));
    too_thin(key, b.thickness, "thick");
    too_thin(key, b.width, "wide");
    too_thin(key, b.height, "tall");
    for (std::size_t k = 0; k < b.centres.size(); ++k) {
      const double y = b.centres[k];
      if (!(y >= 0 && y <= W))
        c.fail(fmt::format("{}.centres[{}]", key, k), format_double(y),
               fmt::format("a number in [0, {}] (m, across the flume; a baffle centred on a wall "
                           "is cut by it)", format_bound(W)));
      for (std::size_t m = 0; m < k; ++m)
        if (std::abs(b.centres[m] - y) < b.width * (1 - 1e-9))
          c.fail(fmt::format("{}.centres[{}]", key, k), format_double(y),
                 fmt::format("a centre at least one width ({} m) from centres[{}] = {}",
                             format_bound(b.width), m, format_double(b.centres[m])));
      spans.push_back({fmt::format("{}.centres[{}]", key, k), b.distance, b.distance + b.thickness,
                       y - b.width / 2, y + b.width / 2, b.height});
    }
  }
  for (std::size_t d = 0; d < s.check_dams.size(); ++d) {
    const CheckDamConfig& m = s.check_dams[d];
    const std::string key = fmt::format("check_dams[{}]", d);
    if (m.distance + m.thickness > f.length * (1 + 1e-12))
      c.fail(key + ".distance", format_double(m.distance),
             fmt::format("a number in [0, {}] (m): the dam must stand on the flume, which is {} m "
                         "long", format_double(f.length - m.thickness), format_bound(f.length)));
    if (m.height > f.wall_height)
      c.fail(key + ".height", format_double(m.height),
             fmt::format("at most the wall height {} (m)", format_bound(f.wall_height)));
    too_thin(key, m.thickness, "thick");
    too_thin(key, m.height, "tall");
    spans.push_back({key, m.distance, m.distance + m.thickness, 0.0, W, m.height});
  }
  for (std::size_t j = 1; j < spans.size(); ++j)
    for (std::size_t i = 0; i < j; ++i) {
      const StructureSpan &a = spans[i], &b = spans[j];
      const double tol = 1e-9 * dx;
      if (std::min(a.x1, b.x1) - std::max(a.x0, b.x0) > tol &&
          std::min(a.y1, b.y1) - std::max(a.y0, b.y0) > tol)
        c.fail(b.key, fmt::format("x in [{:.6g}, {:.6g}], y in [{:.6g}, {:.6g}]", b.x0, b.x1, b.y0, b.y1),
               fmt::format("a structure that does not overlap {} (x in [{:.6g}, {:.6g}], y in "
                           "[{:.6g}, {:.6g}])", a.key, a.x0, a.x1, a.y0, a.y1));
    }
  for (std::size_t i = 0; i < s.gauges.size(); ++i) {
    const double g = s.gauges[i].distance;
    const std::string key = fmt::format("gauges[{}].distance", i);
    if (!(g >= 0 && g <= f.length + f.runout_length))
      c.fail(key, format_double(g),
             fmt::format("a number in [0, {}] (m, on the slope or the run-out floor)",
                         format_bound(f.length + f.runout_length)));
    for (const StructureSpan& sp : spans)
      if (g > sp.x0 && g < sp.x1)
        c.fail(key, format_double(g),
               fmt::format("a distance outside the structures: {} spans [{}, {}] m", sp.key,
                           format_double(sp.x0), format_double(sp.x1)));
  }
  for (std::size_t i = 0; i < s.flow_planes.size(); ++i) {
    const double g = s.flow_planes[i].distance;
    if (g > f.length)
      c.fail(fmt::format("flow_planes[{}].distance", i), format_double(g),
             fmt::format("a number in [0, {}] (m, on the slope)", format_bound(f.length)));
  }
}

}  // namespace

Scene read_scene(const toml::table& root, Context& c) {
  for (auto&& [k, v] : root)
    if (!find_section(k.str())) c.fail(k.str(), v, unknown_table_expected(k.str()));
  const bool flume = root.get("flume") != nullptr;
  if (flume && root.get("tank"))
    c.fail("tank", *root.get("tank"), "no [tank] table: a scene has either [flume] or [tank]");
  // Tables of the other geometry.
  for (const auto name : flume ? std::span<const std::string_view>(tank_tables)
                               : std::span<const std::string_view>(flume_tables))
    if (const toml::node* n = root.get(name); n && name != "flume")
      c.fail(name, *n,
             flume ? fmt::format("no {} in a [flume] scene (the flume sets gravity from its slope)",
                                 find_section(name)->title())
                   : fmt::format("no {} without a [flume] table", find_section(name)->title()));

  Scene s;
  read_table<R>(c, root, "run", run_fields, s.run, false);
  // A flume is 3D; model = "auto" reduces it to what the scene needs.
  const toml::table* run = root.get("run") ? root.get("run")->as_table() : nullptr;
  if (flume && !(run && run->get("dimension"))) s.run.dimension = 3;
  c.dimension = s.run.dimension;
  read_table<Res>(c, root, "resolution", resolution_fields, s.resolution, false);
  read_table<M>(c, root, "material", material_fields, s.material, false);
  read_table<N>(c, root, "numerics", numerics_fields, s.numerics, false);
  s.gauges = read_array<Ga>(c, root, "gauges", gauge_fields, false);
  validate_names(c, s.gauges, "gauges");
  if (flume) {
    s.geometry = GeometryKind::flume;
    read_table<Fl>(c, root, "flume", flume_fields, s.flume, true);
    read_table<Co>(c, root, "container", container_fields, s.container, true);
    s.baffles = read_array<Ba>(c, root, "baffles", baffle_fields, false);
    s.check_dams = read_array<Cd>(c, root, "check_dams", check_dam_fields, false);
    s.flow_planes = read_array<Fp>(c, root, "flow_planes", flow_plane_fields, false);
    validate_names(c, s.flow_planes, "flow_planes");
    s.gravity.angle = s.flume.slope;  // the flume-aligned frame: gravity tilted by the slope
    validate_flume(c, s);
    return s;
  }
  if (!s.run.measure_runout)
    c.fail("run.measure_runout", "false",
           "true: only a [flume] scene can leave out its run-out region (crop the domain)");
  read_table<G>(c, root, "gravity", gravity_fields, s.gravity, false);
  read_table<Tk>(c, root, "tank", tank_fields, s.tank, true);
  s.blocks = read_array<B>(c, root, "blocks", block_fields, true);
  validate_geometry(c, s);
  return s;
}

}  // namespace scene_detail

using namespace scene_detail;

Scene parse_scene(const std::string& toml_text, const std::vector<std::string>& overrides,
                  const std::string& source_name) {
  Context c;
  c.source = source_name;
  toml::table root;
  try {
    root = toml::parse(std::string_view(toml_text), std::string_view(source_name));
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("{}: line {}, column {}: expected valid TOML ({})", source_name,
                                 e.source().begin.line, e.source().begin.column,
                                 one_line(e.description(), 300)));
  }
  for (const auto& o : overrides) apply_override(root, o, c);
  return read_scene(root, c);
}

Scene load_scene(const std::string& path, const std::vector<std::string>& overrides) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(fmt::format("{}: cannot read the scene file (it is a directory): expected "
                                 "a readable TOML file",
                                 path));
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw InputError(fmt::format("{}: cannot read the scene file ({}): expected a readable TOML "
                                 "file",
                                 path, std::strerror(errno)));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad())
    throw InputError(fmt::format("{}: cannot read the scene file (read error): expected a "
                                 "readable TOML file",
                                 path));
  Scene s = parse_scene(text.str(), overrides, path);
  s.name = std::filesystem::path(path).stem().string();
  return s;
}

}  // namespace sph
