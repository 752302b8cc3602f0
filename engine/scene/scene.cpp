// Scene files: parsing, validation, --set overrides and resolved.toml (DESIGN.md, "Scene files").
//
// Every section is described once, by a table of Field entries (key, struct member, unit, range,
// enum choices, required or defaulted), in the style of SWIFT's parameter parser. The same
// tables drive reading, the unknown-key check, the --set schema check and to_toml, so a key is
// added in exactly one place. Cross-field checks (geometry, gauges) run after all sections are
// read.
#include "scene/scene.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <set>
#include <span>
#include <sstream>
#include <string_view>
#include <type_traits>
#include <variant>

namespace sph {
namespace {

constexpr double inf = std::numeric_limits<double>::infinity();

// ------------------------------------------------------------------------------------------
// Formatting of values (error messages and to_toml).

// Shortest representation that reads back to the same double, always with a '.' or an
// exponent so that TOML reads it as a float.
std::string format_double(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

// A bound in a range description: 90, not 90.0.
std::string format_bound(double v) { return fmt::format("{}", v); }

std::string quote(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
          out += fmt::format("\\u{:04X}", static_cast<unsigned>(static_cast<unsigned char>(c)));
        else
          out += c;
    }
  }
  return out + "\"";
}

std::string format_node(const toml::node& node) {
  std::string out;
  node.visit([&](auto&& v) {
    using T = std::remove_cvref_t<decltype(v)>;
    if constexpr (std::is_same_v<T, toml::table>) {
      out = "{";
      bool first = true;
      for (auto&& [k, x] : v) {
        out += first ? "" : ", ";
        first = false;
        out += fmt::format("{} = {}", k.str(), format_node(x));
      }
      out += "}";
    } else if constexpr (std::is_same_v<T, toml::array>) {
      out = "[";
      for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + format_node(*v.get(i));
      out += "]";
    } else if constexpr (std::is_same_v<T, toml::value<std::string>>) {
      out = quote(v.get());
    } else if constexpr (std::is_same_v<T, toml::value<std::int64_t>>) {
      out = fmt::format("{}", v.get());
    } else if constexpr (std::is_same_v<T, toml::value<double>>) {
      out = format_double(v.get());
    } else if constexpr (std::is_same_v<T, toml::value<bool>>) {
      out = v.get() ? "true" : "false";
    } else {  // dates and times
      std::ostringstream os;
      os << v;
      out = os.str();
    }
  });
  return out;
}

// Error messages are one line; long values are cut.
std::string one_line(std::string_view s, std::size_t max_chars = 100) {
  std::string out;
  for (const char c : s) out += (c == '\n' || c == '\r') ? ' ' : c;
  if (out.size() > max_chars) out = out.substr(0, max_chars - 3) + "...";
  return out;
}

std::string join(std::span<const std::string_view> items, std::string_view sep,
                 std::string_view before = "", std::string_view after = "") {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i)
    out += fmt::format("{}{}{}{}", i ? sep : "", before, items[i], after);
  return out;
}

// ------------------------------------------------------------------------------------------
// The schema.

struct Range {
  double lo = -inf, hi = inf;
  bool lo_open = false, hi_open = false;

  bool contains(double v) const {
    return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
  std::string describe() const {
    const bool has_lo = lo > -inf, has_hi = hi < inf;
    if (!has_lo && !has_hi) return "";
    if (!has_hi) return fmt::format(" {} {}", lo_open ? ">" : ">=", format_bound(lo));
    if (!has_lo) return fmt::format(" {} {}", hi_open ? "<" : "<=", format_bound(hi));
    return fmt::format(" in {}{}, {}{}", lo_open ? '(' : '[', format_bound(lo), format_bound(hi),
                       hi_open ? ')' : ']');
  }
};

constexpr Range any_value{};
constexpr Range positive{0.0, inf, true, false};
constexpr Range non_negative{0.0, inf, false, false};
constexpr Range closed(double a, double b) { return {a, b, false, false}; }
constexpr Range open(double a, double b) { return {a, b, true, true}; }
constexpr Range closed_open(double a, double b) { return {a, b, false, true}; }
constexpr Range open_closed(double a, double b) { return {a, b, true, false}; }

struct Choice {
  std::string_view text;
  int value;
};

template <class E>
constexpr Choice choice(std::string_view text, E e) {
  return {text, static_cast<int>(e)};
}

constexpr Choice model_choices[] = {choice("auto", ModelChoice::automatic),
                                    choice("full", ModelChoice::full)};
constexpr Choice material_choices[] = {choice("granular", MaterialModel::granular),
                                       choice("newtonian", MaterialModel::newtonian)};
constexpr Choice floor_choices[] = {choice("no-slip", WallKind::no_slip),
                                    choice("free-slip", WallKind::free_slip),
                                    choice("coulomb", WallKind::coulomb)};
constexpr Choice wall_choices[] = {choice("no-slip", WallKind::no_slip),
                                   choice("free-slip", WallKind::free_slip),
                                   choice("open", WallKind::open)};

constexpr Choice flume_floor_choices[] = {choice("no-slip", WallKind::no_slip),
                                          choice("coulomb", WallKind::coulomb)};
constexpr Choice flume_wall_choices[] = {choice("free-slip", WallKind::free_slip),
                                         choice("no-slip", WallKind::no_slip),
                                         choice("coulomb", WallKind::coulomb)};

using Vec3 = std::array<double, 3>;
using Numbers = std::vector<double>;

template <class S>
using Member = std::variant<double S::*, int S::*, bool S::*, std::string S::*, Vec3 S::*,
                            Numbers S::*, ModelChoice S::*, MaterialModel S::*, WallKind S::*>;

// One key of a section. A key that is not `required` keeps the struct's default when absent.
template <class S>
struct Field {
  std::string_view key{};
  Member<S> member{};
  std::string_view unit{};            // shown in errors and in the to_toml comment
  std::string_view note{};            // the rest of the to_toml comment
  Range range = any_value;            // numbers: checked together with the type
  std::span<const Choice> choices{};  // enums
  bool required = false;
  std::string_view expected{};        // replaces the generated description when set
};

using R = RunConfig;
const Field<R> run_fields[] = {
    {.key = "dimension", .member = &R::dimension, .note = "2 (plane strain, x-z) or 3",
     .range = closed(2, 3), .expected = "2 or 3"},
    {.key = "model", .member = &R::model, .note = "auto | full", .choices = model_choices},
    {.key = "measure_runout", .member = &R::measure_runout,
     .note = "false: model = auto crops a flume past its last structure or probe (no run-out)"},
    {.key = "crop_margin", .member = &R::crop_margin, .unit = "m",
     .note = "how far past it the cropped domain reaches (at least 8h)", .range = non_negative},
    {.key = "end_time", .member = &R::end_time, .unit = "s", .note = "simulated time",
     .range = positive},
    {.key = "output_interval", .member = &R::output_interval, .unit = "s",
     .note = "series.h5 sampling", .range = positive},
    {.key = "load_interval", .member = &R::load_interval, .unit = "s",
     .note = "structure loads measured this often; a sample is their mean since the last; 0 = the load at the sample",
     .range = non_negative},
    {.key = "snapshot_interval", .member = &R::snapshot_interval, .unit = "s",
     .note = "particles.h5 snapshots; 0 = only the last", .range = non_negative},
    {.key = "checkpoint_interval", .member = &R::checkpoint_interval, .unit = "s",
     .note = "simulated time between checkpoint.h5 writes; 0 = only on SIGTERM",
     .range = non_negative},
    {.key = "stop_at_rest", .member = &R::stop_at_rest, .note = "stop once the flow is at rest"},
    {.key = "rest_fraction", .member = &R::rest_fraction,
     .note = "at rest: E_K below this fraction of its peak ...", .range = open(0, 1)},
    {.key = "rest_hold", .member = &R::rest_hold, .unit = "s", .note = "... for this long",
     .range = positive},
};

using Res = ResolutionConfig;
const Field<Res> resolution_fields[] = {
    {.key = "dx", .member = &Res::dx, .unit = "m", .note = "initial particle spacing",
     .range = positive},
    {.key = "h_factor", .member = &Res::h_factor, .note = "h = h_factor * dx",
     .range = closed(1.2, 2.5)},
};

using M = MaterialConfig;
const Field<M> material_fields[] = {
    {.key = "model", .member = &M::model, .note = "granular | newtonian",
     .choices = material_choices},
    {.key = "density", .member = &M::density, .unit = "kg/m3", .note = "rho0",
     .range = positive},
    {.key = "friction_angle", .member = &M::friction_angle, .unit = "deg",
     .note = "phi (granular)", .range = closed_open(0, 90)},
    {.key = "cohesion", .member = &M::cohesion, .unit = "Pa", .note = "granular",
     .range = non_negative},
    {.key = "viscosity", .member = &M::viscosity, .unit = "Pa s",
     .note = "eta0 (granular) or the Newtonian viscosity", .range = non_negative},
};

using N = NumericsConfig;
const Field<N> numerics_fields[] = {
    {.key = "sound_speed", .member = &N::sound_speed, .unit = "m/s", .note = "c in Eq. 15",
     .range = positive},
    {.key = "cfl", .member = &N::cfl, .note = "C_CFL in Eq. 27", .range = open_closed(0, 1)},
    {.key = "artificial_viscosity", .member = &N::artificial_viscosity,
     .note = "alpha_pi in Eq. 10", .range = non_negative},
    {.key = "density_diffusion", .member = &N::density_diffusion, .note = "delta in Eq. 9",
     .range = non_negative},
    {.key = "shifting", .member = &N::shifting, .note = "particle shifting, Eqs. 28-33"},
    {.key = "shifting_threshold", .member = &N::shifting_threshold,
     .note = "kernel-sum threshold of Eq. 33", .range = closed(0, 1.5)},
    {.key = "shifting_surface", .member = &N::shifting_surface,
     .note = "below this kernel sum only the shift along the surface is applied",
     .range = closed(0, 1.5)},
    {.key = "shifting_coefficient", .member = &N::shifting_coefficient,
     .note = "scales Eq. 28 (2.0 gives Sun et al.'s form)", .range = non_negative},
    {.key = "strain_rate_floor", .member = &N::strain_rate_floor, .unit = "1/s",
     .note = "guard in Eq. 20", .range = positive},
    {.key = "boundary_layers", .member = &N::boundary_layers,
     .note = "virtual-particle layers; 0 = enough to cover 2h", .range = closed(0, 10)},
    {.key = "structure_contact", .member = &N::structure_contact,
     .note = "baffles and check dams push out material that got into them"},
    {.key = "tension_cutoff", .member = &N::tension_cutoff,
     .note = "granular: the density never falls below rho0, so p >= 0"},
    {.key = "density_bound", .member = &N::density_bound,
     .note = "watchdog: rho in [(1-b) rho0, (1+b) rho0]", .range = open(0, 1)},
};

using G = GravityConfig;
const Field<G> gravity_fields[] = {
    {.key = "g", .member = &G::g, .unit = "m/s2", .range = non_negative},
    {.key = "angle", .member = &G::angle, .unit = "deg",
     .note = "tilt in the x-z plane: g (sin a, 0, -cos a)", .range = open(-90, 90)},
};

using Tk = TankConfig;
const Field<Tk> tank_fields[] = {
    {.key = "length", .member = &Tk::length, .unit = "m", .note = "x", .range = positive},
    {.key = "width", .member = &Tk::width, .unit = "m", .note = "y (3D only)"},  // > 0 in 3D, below
    {.key = "height", .member = &Tk::height, .unit = "m", .note = "z", .range = positive},
    {.key = "floor", .member = &Tk::floor, .note = "no-slip | free-slip | coulomb",
     .choices = floor_choices},
    {.key = "floor_friction_angle", .member = &Tk::floor_friction_angle, .unit = "deg",
     .note = "coulomb floor only", .range = closed_open(0, 90)},
    {.key = "walls", .member = &Tk::walls, .note = "no-slip | free-slip | open",
     .choices = wall_choices},
    {.key = "periodic_x", .member = &Tk::periodic_x, .note = "periodic in x"},
};

using B = BlockConfig;
const Field<B> block_fields[] = {
    {.key = "min", .member = &B::min, .unit = "m", .note = "lower corner [x, y, z]",
     .required = true},
    {.key = "max", .member = &B::max, .unit = "m", .note = "upper corner [x, y, z]",
     .required = true},
    {.key = "velocity", .member = &B::velocity, .unit = "m/s", .note = "initial velocity"},
};

using Ga = GaugeConfig;
const Field<Ga> gauge_fields[] = {
    {.key = "name", .member = &Ga::name, .note = "gauge name (a key in summary.toml)",
     .required = true, .expected = "a string"},
    {.key = "distance", .member = &Ga::distance, .unit = "m",
     .note = "along the tank from x = 0, or along the flume from the gate", .required = true},
};

using Fl = FlumeConfig;
const Field<Fl> flume_fields[] = {
    {.key = "slope", .member = &Fl::slope, .unit = "deg", .note = "to the horizontal",
     .range = closed_open(0, 60)},
    {.key = "length", .member = &Fl::length, .unit = "m", .note = "gate to toe",
     .range = positive},
    {.key = "width", .member = &Fl::width, .unit = "m", .range = positive},
    {.key = "wall_height", .member = &Fl::wall_height, .unit = "m", .note = "normal to the bed",
     .range = positive},
    {.key = "runout_length", .member = &Fl::runout_length, .unit = "m",
     .note = "horizontal run-out region past the toe", .range = positive},
    {.key = "floor", .member = &Fl::floor, .note = "no-slip | coulomb",
     .choices = flume_floor_choices},
    {.key = "floor_friction_angle", .member = &Fl::floor_friction_angle, .unit = "deg",
     .note = "coulomb floor only", .range = closed_open(0, 90)},
    {.key = "walls", .member = &Fl::walls, .note = "free-slip | no-slip | coulomb",
     .choices = flume_wall_choices},
    {.key = "wall_friction_angle", .member = &Fl::wall_friction_angle, .unit = "deg",
     .note = "coulomb walls only", .range = closed_open(0, 90)},
};

using Co = ContainerConfig;
const Field<Co> container_fields[] = {
    {.key = "length", .member = &Co::length, .unit = "m", .note = "along the flume, behind the gate",
     .range = positive},
    {.key = "volume", .member = &Co::volume, .unit = "m3", .note = "material volume",
     .range = positive},
    {.key = "height", .member = &Co::height, .unit = "m", .note = "normal to the bed",
     .range = positive},
};

using Ba = BaffleRowConfig;
const Field<Ba> baffle_fields[] = {
    {.key = "distance", .member = &Ba::distance, .unit = "m",
     .note = "gate to the upstream face", .range = non_negative, .required = true},
    {.key = "height", .member = &Ba::height, .unit = "m", .range = positive, .required = true},
    {.key = "width", .member = &Ba::width, .unit = "m", .note = "across the flume",
     .range = positive, .required = true},
    {.key = "thickness", .member = &Ba::thickness, .unit = "m", .note = "along the flow",
     .range = positive, .required = true},
    {.key = "centres", .member = &Ba::centres, .unit = "m", .note = "y of each baffle",
     .required = true},
};

using Cd = CheckDamConfig;
const Field<Cd> check_dam_fields[] = {
    {.key = "distance", .member = &Cd::distance, .unit = "m",
     .note = "gate to the upstream face", .range = non_negative, .required = true},
    {.key = "height", .member = &Cd::height, .unit = "m", .range = positive, .required = true},
    {.key = "thickness", .member = &Cd::thickness, .unit = "m", .note = "along the flow",
     .range = positive, .required = true},
};

using Fp = FlowPlaneConfig;
const Field<Fp> flow_plane_fields[] = {
    {.key = "name", .member = &Fp::name, .note = "flow plane name (a key in summary.toml)",
     .required = true, .expected = "a string"},
    {.key = "distance", .member = &Fp::distance, .unit = "m", .note = "from the gate",
     .range = non_negative, .required = true},
};

template <class S>
std::vector<std::string_view> keys_of(std::span<const Field<S>> fields) {
  std::vector<std::string_view> keys;
  for (const auto& f : fields) keys.push_back(f.key);
  return keys;
}

struct SectionInfo {
  std::string_view name;
  bool is_array;  // [[blocks]] rather than [run]
  std::vector<std::string_view> keys;
  std::string title() const { return is_array ? fmt::format("[[{}]]", name) : fmt::format("[{}]", name); }
};

const std::vector<SectionInfo>& sections() {
  static const std::vector<SectionInfo> all = {
      {"run", false, keys_of<R>(run_fields)},
      {"resolution", false, keys_of<Res>(resolution_fields)},
      {"material", false, keys_of<M>(material_fields)},
      {"numerics", false, keys_of<N>(numerics_fields)},
      {"gravity", false, keys_of<G>(gravity_fields)},
      {"tank", false, keys_of<Tk>(tank_fields)},
      {"blocks", true, keys_of<B>(block_fields)},
      {"gauges", true, keys_of<Ga>(gauge_fields)},
      {"flume", false, keys_of<Fl>(flume_fields)},
      {"container", false, keys_of<Co>(container_fields)},
      {"baffles", true, keys_of<Ba>(baffle_fields)},
      {"check_dams", true, keys_of<Cd>(check_dam_fields)},
      {"flow_planes", true, keys_of<Fp>(flow_plane_fields)},
  };
  return all;
}

const SectionInfo* find_section(std::string_view name) {
  for (const auto& s : sections())
    if (s.name == name) return &s;
  return nullptr;
}


// ------------------------------------------------------------------------------------------
// Hints for unknown keys.

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string hint(std::string_view key, std::span<const std::string_view> known) {
  std::string_view best;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  for (const auto k : known) {
    const std::size_t d = edit_distance(key, k);
    if (d < best_d) best_d = d, best = k;
  }
  const std::size_t limit = std::clamp<std::size_t>(key.size() / 3, 1, 3);
  if (!best.empty() && best_d <= limit) return fmt::format(" (did you mean {}?)", best);
  return "";
}

// Where the key would belong, if it is a key of some section: " (dx belongs in [resolution])".
std::string belongs_hint(std::string_view key, const SectionInfo* here) {
  for (const auto& s : sections())
    if (&s != here && std::find(s.keys.begin(), s.keys.end(), key) != s.keys.end())
      return fmt::format(" ({} belongs in {})", key, s.title());
  return "";
}

std::string unknown_table_expected(std::string_view key) {
  std::vector<std::string_view> names;
  std::vector<std::string> titles;
  for (const auto& s : sections()) names.push_back(s.name), titles.push_back(s.title());
  std::vector<std::string_view> title_views(titles.begin(), titles.end());
  std::string h = hint(key, names);
  if (h.empty()) h = belongs_hint(key, nullptr);
  return fmt::format("one of the tables {}{}", join(title_views, ", "), h);
}

std::string unknown_key_expected(const SectionInfo& section, std::string_view key) {
  std::string h = hint(key, section.keys);
  if (h.empty()) h = belongs_hint(key, &section);
  return fmt::format("one of the {} keys {}{}", section.title(), join(section.keys, ", "), h);
}

// ------------------------------------------------------------------------------------------
// Reading.

class Context {
 public:
  std::string source;
  std::set<std::string> overridden;  // keys set by --set: their errors say so
  int dimension = 2;

  [[noreturn]] void fail(std::string_view key, std::string_view value,
                         std::string_view expected) const {
    const bool from_set = overridden.count(std::string(key)) != 0;
    throw InputError(fmt::format("{}{}: {} = {}: expected {}", source, from_set ? " (--set)" : "",
                                 key, one_line(value), one_line(expected, 400)));
  }
  [[noreturn]] void fail(std::string_view key, const toml::node& value,
                         std::string_view expected) const {
    fail(key, format_node(value), expected);
  }
};

std::string full_key(std::string_view prefix, std::string_view key) {
  return prefix.empty() ? std::string(key) : fmt::format("{}.{}", prefix, key);
}

std::string vector_expected(int dimension) {
  return dimension == 3 ? "an array of 3 numbers [x, y, z]"
                        : "an array of 2 numbers [x, z] or 3 numbers [x, y, z]";
}

// What the key expects, type and range at once: "a number in [0, 90) (deg)".
template <class S>
std::string expected_of(const Field<S>& f, int dimension) {
  if (!f.expected.empty()) return std::string(f.expected);
  const std::string unit = f.unit.empty() ? "" : fmt::format(" ({})", f.unit);
  return std::visit(
      [&](auto member) -> std::string {
        using V = std::remove_cvref_t<decltype(std::declval<S&>().*member)>;
        if constexpr (std::is_same_v<V, double>) return "a number" + f.range.describe() + unit;
        else if constexpr (std::is_same_v<V, int>) return "an integer" + f.range.describe() + unit;
        else if constexpr (std::is_same_v<V, bool>) return "true or false";
        else if constexpr (std::is_same_v<V, std::string>) return "a string";
        else if constexpr (std::is_same_v<V, Vec3>) return vector_expected(dimension) + unit;
        else if constexpr (std::is_same_v<V, Numbers>) return "a non-empty array of numbers" + unit;
        else {
          std::vector<std::string_view> texts;
          for (const auto& c : f.choices) texts.push_back(c.text);
          return "one of " + join(texts, ", ", "\"", "\"");
        }
      },
      f.member);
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

bool is_bare_key(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char ch) {
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
           ch == '_' || ch == '-';
  });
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

constexpr std::string_view tank_tables[] = {"tank", "blocks", "gravity"};
constexpr std::string_view flume_tables[] = {"flume", "container", "baffles", "check_dams",
                                             "flow_planes"};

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

// ------------------------------------------------------------------------------------------
// --set overrides.

std::string_view trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

bool is_bare_word(std::string_view s) {
  return is_bare_key(s) && ((s[0] >= 'a' && s[0] <= 'z') || (s[0] >= 'A' && s[0] <= 'Z'));
}

void apply_override(toml::table& root, std::string_view text, Context& c) {
  const std::string label = c.source + " (--set)";
  const auto fail = [&](std::string_view key, std::string_view value, std::string_view expected) {
    throw InputError(fmt::format("{}: {} = {}: expected {}", label, one_line(key), one_line(value),
                                 one_line(expected, 400)));
  };
  const auto eq = text.find('=');
  if (eq == std::string_view::npos)
    fail(trim(text), "(no '=')", "key=value, for example material.friction_angle=30");
  const std::string_view key = trim(text.substr(0, eq));
  const std::string_view value = trim(text.substr(eq + 1));
  if (key.empty()) fail("(no key)", value, "key=value, for example material.friction_angle=30");

  const auto path = parse_key_path(key);
  if (!path) fail(key, value, "a dotted key such as material.friction_angle or blocks[0].max");
  const KeyPathPart& head = path->front();
  const SectionInfo* section = find_section(head.name);
  if (!section) fail(key, value, unknown_table_expected(head.name));
  {
    const auto in = [&](std::span<const std::string_view> names) {
      return std::find(names.begin(), names.end(), head.name) != names.end();
    };
    const bool flume_scene = root.get("flume") != nullptr;
    if (flume_scene ? in(tank_tables) : in(flume_tables))
      fail(key, value,
           fmt::format("a key of this scene's geometry: {} needs a {} scene, and this is a {} "
                       "scene", section->title(), flume_scene ? "[tank]" : "[flume]",
                       flume_scene ? "[flume]" : "[tank]"));
  }
  if (path->size() != 2)
    fail(key, value,
         fmt::format("a key of the form {}.KEY, with KEY one of {}", head.name,
                     join(section->keys, ", ")));
  if (section->is_array && !head.index)
    fail(key, value, fmt::format("an entry index, as in {}[0].{}", head.name, (*path)[1].name));
  if (!section->is_array && head.index)
    fail(key, value, fmt::format("no index: {} is a single table", section->title()));
  const std::string& leaf = (*path)[1].name;
  if ((*path)[1].index) fail(key, value, fmt::format("a key of {} without an index", section->title()));
  if (std::find(section->keys.begin(), section->keys.end(), leaf) == section->keys.end())
    fail(key, value, unknown_key_expected(*section, leaf));

  // The value, as TOML; a bare word such as free-slip is taken as a string.
  toml::table parsed;
  try {
    const std::string doc = fmt::format("v = {}", value);
    parsed = toml::parse(std::string_view(doc), std::string_view("--set"));
  } catch (const toml::parse_error&) {
    if (!is_bare_word(value))
      fail(key, value, "a TOML value such as 30, 2.5e-3, true, \"free-slip\" or [0, 0, 0]");
    parsed.insert("v", std::string(value));
  }
  if (parsed.size() != 1 || !parsed.get("v"))
    fail(key, value, "a single TOML value such as 30, 2.5e-3, true, \"free-slip\" or [0, 0, 0]");
  const toml::node& node = *parsed.get("v");

  std::string canonical;
  if (!section->is_array) {
    if (!root.get(head.name)) root.insert(head.name, toml::table{});
    toml::table* t = root.get(head.name)->as_table();
    if (!t) c.fail(head.name, *root.get(head.name), fmt::format("a table {}", section->title()));
    t->insert_or_assign(leaf, node);
    canonical = fmt::format("{}.{}", head.name, leaf);
  } else {
    if (!root.get(head.name)) root.insert(head.name, toml::array{});
    toml::array* a = root.get(head.name)->as_array();
    if (!a)
      c.fail(head.name, *root.get(head.name),
             fmt::format("an array of tables {}", section->title()));
    const std::size_t i = *head.index;
    if (i > a->size())
      fail(key, value,
           fmt::format("an index from 0 to {} ({} appends a new {} entry)", a->size(), a->size(),
                       section->title()));
    if (i == a->size()) a->push_back(toml::table{});
    toml::table* t = a->get(i)->as_table();
    const std::string entry = fmt::format("{}[{}]", head.name, i);
    if (!t) c.fail(entry, *a->get(i), fmt::format("a table (a {} entry)", section->title()));
    t->insert_or_assign(leaf, node);
    canonical = fmt::format("{}.{}", entry, leaf);
  }
  c.overridden.insert(canonical);
}

// ------------------------------------------------------------------------------------------
// to_toml.

template <class S, class V>
std::string write_value(const Field<S>& f, const V& v) {
  if constexpr (std::is_same_v<V, double>) return format_double(v);
  else if constexpr (std::is_same_v<V, int>) return fmt::format("{}", v);
  else if constexpr (std::is_same_v<V, bool>) return v ? "true" : "false";
  else if constexpr (std::is_same_v<V, std::string>) return quote(v);
  else if constexpr (std::is_same_v<V, Vec3>)
    return fmt::format("[{}, {}, {}]", format_double(v[0]), format_double(v[1]), format_double(v[2]));
  else if constexpr (std::is_same_v<V, Numbers>) {
    std::vector<std::string> parts;
    for (const double x : v) parts.push_back(format_double(x));
    return fmt::format("[{}]", fmt::join(parts, ", "));
  }
  else {
    for (const auto& ch : f.choices)
      if (ch.value == static_cast<int>(v)) return quote(ch.text);
    throw std::logic_error(fmt::format("to_toml: no text for the value of {}", f.key));
  }
}

template <class S>
void write_fields(std::string& out, std::span<const Field<S>> fields, const S& s) {
  for (const auto& f : fields) {
    const std::string line = std::visit(
        [&](auto member) { return fmt::format("{} = {}", f.key, write_value(f, s.*member)); },
        f.member);
    std::string comment(f.unit);
    if (!f.note.empty()) comment += (comment.empty() ? "" : ", ") + std::string(f.note);
    out += fmt::format("{:<36} # {}\n", line, comment);
  }
}

}  // namespace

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

std::string to_toml(const Scene& s) {
  std::string out;
  out += s.name.empty() ? "# Resolved scene" : fmt::format("# Resolved scene {}", quote(s.name));
  out += ": every key, defaults included; units in the comments.\n";
  const auto table = [&](std::string_view title) { out += fmt::format("\n{}\n", title); };
  table("[run]");
  write_fields<R>(out, run_fields, s.run);
  table("[resolution]");
  write_fields<Res>(out, resolution_fields, s.resolution);
  table("[material]");
  write_fields<M>(out, material_fields, s.material);
  table("[numerics]");
  write_fields<N>(out, numerics_fields, s.numerics);
  if (s.geometry == GeometryKind::flume) {
    table("[flume]");
    write_fields<Fl>(out, flume_fields, s.flume);
    table("[container]");
    write_fields<Co>(out, container_fields, s.container);
    for (const auto& b : s.baffles) {
      table("[[baffles]]");
      write_fields<Ba>(out, baffle_fields, b);
    }
    for (const auto& d : s.check_dams) {
      table("[[check_dams]]");
      write_fields<Cd>(out, check_dam_fields, d);
    }
    for (const auto& p : s.flow_planes) {
      table("[[flow_planes]]");
      write_fields<Fp>(out, flow_plane_fields, p);
    }
  } else {
    table("[gravity]");
    write_fields<G>(out, gravity_fields, s.gravity);
    table("[tank]");
    write_fields<Tk>(out, tank_fields, s.tank);
    for (const auto& b : s.blocks) {
      table("[[blocks]]");
      write_fields<B>(out, block_fields, b);
    }
  }
  if (s.gauges.empty()) out += "\n# no [[gauges]]\n";
  for (const auto& g : s.gauges) {
    table("[[gauges]]");
    write_fields<Ga>(out, gauge_fields, g);
  }
  return out;
}

std::optional<std::vector<KeyPathPart>> parse_key_path(std::string_view key) {
  std::vector<KeyPathPart> parts;
  std::size_t pos = 0;
  while (true) {
    const std::size_t dot = key.find('.', pos);
    std::string_view seg = key.substr(pos, dot == std::string_view::npos ? key.npos : dot - pos);
    KeyPathPart part;
    if (const auto open_br = seg.find('['); open_br != std::string_view::npos) {
      if (seg.back() != ']') return std::nullopt;
      const std::string_view digits = seg.substr(open_br + 1, seg.size() - open_br - 2);
      if (digits.empty() || digits.size() > 9 ||
          !std::all_of(digits.begin(), digits.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
        return std::nullopt;
      part.index = std::stoul(std::string(digits));
      seg = seg.substr(0, open_br);
    }
    if (!is_bare_key(seg)) return std::nullopt;
    part.name = std::string(seg);
    parts.push_back(std::move(part));
    if (dot == std::string_view::npos) break;
    pos = dot + 1;
  }
  return parts;
}

}  // namespace sph
