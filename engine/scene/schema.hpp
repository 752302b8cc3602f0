#pragma once
// The scene schema, shared by the units of engine/scene (not a public header: users include
// scene/scene.hpp). Every section is described once, by a table of Field entries (key, struct
// member, unit, meaning, range, enum choices, required or defaulted), in the style of SWIFT's
// parameter parser. The same tables drive reading (validation.cpp), the unknown-key check, the
// --set schema check (overrides.cpp), to_toml and the key reference (writer.cpp), so a key is
// added in exactly one place.
#include "scene/scene.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <array>
#include <limits>
#include <set>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace sph::scene_detail {

inline constexpr double inf = std::numeric_limits<double>::infinity();

// ------------------------------------------------------------------------------------------
// Formatting of values (error messages and to_toml).

// Shortest representation that reads back to the same double, always with a '.' or an
// exponent so that TOML reads it as a float.
std::string format_double(double v);
// A bound in a range description: 90, not 90.0.
std::string format_bound(double v);
std::string quote(std::string_view s);
std::string format_node(const toml::node& node);
// Error messages are one line; long values are cut.
std::string one_line(std::string_view s, std::size_t max_chars = 100);
std::string join(std::span<const std::string_view> items, std::string_view sep,
                 std::string_view before = "", std::string_view after = "");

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

inline constexpr Range any_value{};
inline constexpr Range positive{0.0, inf, true, false};
inline constexpr Range non_negative{0.0, inf, false, false};
inline constexpr Range closed(double a, double b) { return {a, b, false, false}; }
inline constexpr Range open(double a, double b) { return {a, b, true, true}; }
inline constexpr Range closed_open(double a, double b) { return {a, b, false, true}; }
inline constexpr Range open_closed(double a, double b) { return {a, b, true, false}; }

struct Choice {
  std::string_view text;
  int value;
};

template <class E>
inline constexpr Choice choice(std::string_view text, E e) {
  return {text, static_cast<int>(e)};
}

inline constexpr Choice model_choices[] = {choice("auto", ModelChoice::automatic),
                                    choice("full", ModelChoice::full)};
inline constexpr Choice material_choices[] = {choice("granular", MaterialModel::granular),
                                       choice("newtonian", MaterialModel::newtonian)};
inline constexpr Choice floor_choices[] = {choice("no-slip", WallKind::no_slip),
                                    choice("free-slip", WallKind::free_slip),
                                    choice("coulomb", WallKind::coulomb)};
inline constexpr Choice wall_choices[] = {choice("no-slip", WallKind::no_slip),
                                   choice("free-slip", WallKind::free_slip),
                                   choice("open", WallKind::open)};

inline constexpr Choice flume_floor_choices[] = {choice("no-slip", WallKind::no_slip),
                                          choice("coulomb", WallKind::coulomb)};
inline constexpr Choice flume_wall_choices[] = {choice("free-slip", WallKind::free_slip),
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
  bool omit_default = false;          // to_toml leaves the key out while it holds its default
};

using R = RunConfig;
inline const Field<R> run_fields[] = {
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
     .note = "structure loads measured this often, each at two consecutive steps; a sample is their mean since the last; 0 = the load at the sample",
     .range = non_negative},
    {.key = "load_window", .member = &R::load_window, .unit = "s",
     .note = "the impact load is the largest trailing mean of the load measurements over this",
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
    {.key = "runout_quantile", .member = &R::runout_quantile,
     .note = "run-out: the distance past the toe beyond which this fraction of the volume lies",
     .range = open(0, 1)},
};

using Res = ResolutionConfig;
inline const Field<Res> resolution_fields[] = {
    {.key = "dx", .member = &Res::dx, .unit = "m", .note = "initial particle spacing",
     .range = positive},
    {.key = "h_factor", .member = &Res::h_factor, .note = "h = h_factor * dx",
     .range = closed(1.2, 2.5)},
    {.key = "jitter", .member = &Res::jitter,
     .note = "displaces each material particle of the initial lattice by at most jitter * dx "
             "(seeded, uniform per axis); 0 = the lattice itself; in resolved.toml only when set",
     .range = closed(0, 0.25), .omit_default = true},
    {.key = "seed", .member = &Res::seed, .note = "seed of the jitter's displacements; in resolved.toml only when set",
     .range = closed(0, 2147483647), .omit_default = true},
};

using M = MaterialConfig;
inline const Field<M> material_fields[] = {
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
inline const Field<N> numerics_fields[] = {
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
    {.key = "sleep", .member = &N::sleep,
     .note = "material slower than the sleep speed with all its neighbours for sleep_time is no "
             "longer computed until something near it moves (docs/theory/sleep.md)",
     .omit_default = true},
    {.key = "sleep_speed", .member = &N::sleep_speed,
     .note = "the sleep speed, as a fraction of the largest speed of the run so far",
     .range = open(0, 1), .omit_default = true},
    {.key = "sleep_time", .member = &N::sleep_time, .unit = "s",
     .note = "how long a particle and its neighbours stay below the sleep speed before it sleeps",
     .range = positive, .omit_default = true},
};

using G = GravityConfig;
inline const Field<G> gravity_fields[] = {
    {.key = "g", .member = &G::g, .unit = "m/s2", .note = "gravitational acceleration",
     .range = non_negative},
    {.key = "angle", .member = &G::angle, .unit = "deg",
     .note = "tilt in the x-z plane: g (sin a, 0, -cos a)", .range = open(-90, 90)},
};

using Tk = TankConfig;
inline const Field<Tk> tank_fields[] = {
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
inline const Field<B> block_fields[] = {
    {.key = "min", .member = &B::min, .unit = "m", .note = "lower corner [x, y, z]; y is ignored in 2D",
     .required = true},
    {.key = "max", .member = &B::max, .unit = "m", .note = "upper corner [x, y, z]",
     .required = true},
    {.key = "velocity", .member = &B::velocity, .unit = "m/s", .note = "initial velocity"},
};

using Ga = GaugeConfig;
inline const Field<Ga> gauge_fields[] = {
    {.key = "name", .member = &Ga::name, .note = "gauge name (a key in summary.toml)",
     .required = true, .expected = "a string"},
    {.key = "distance", .member = &Ga::distance, .unit = "m",
     .note = "along the tank from x = 0, or along the flume from the gate", .required = true},
};

using Fl = FlumeConfig;
inline const Field<Fl> flume_fields[] = {
    {.key = "slope", .member = &Fl::slope, .unit = "deg", .note = "to the horizontal",
     .range = closed_open(0, 60)},
    {.key = "length", .member = &Fl::length, .unit = "m", .note = "gate to toe",
     .range = positive},
    {.key = "width", .member = &Fl::width, .unit = "m", .note = "between the side walls",
     .range = positive},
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
inline const Field<Co> container_fields[] = {
    {.key = "length", .member = &Co::length, .unit = "m", .note = "along the flume, behind the gate",
     .range = positive},
    {.key = "volume", .member = &Co::volume, .unit = "m3", .note = "material volume",
     .range = positive},
    {.key = "height", .member = &Co::height, .unit = "m", .note = "normal to the bed",
     .range = positive},
};

using Ba = BaffleRowConfig;
inline const Field<Ba> baffle_fields[] = {
    {.key = "distance", .member = &Ba::distance, .unit = "m",
     .note = "gate to the upstream face", .range = non_negative, .required = true},
    {.key = "height", .member = &Ba::height, .unit = "m", .note = "normal to the bed",
     .range = positive, .required = true},
    {.key = "width", .member = &Ba::width, .unit = "m", .note = "across the flume",
     .range = positive, .required = true},
    {.key = "thickness", .member = &Ba::thickness, .unit = "m", .note = "along the flow",
     .range = positive, .required = true},
    {.key = "centres", .member = &Ba::centres, .unit = "m", .note = "y of each baffle",
     .required = true},
};

using Cd = CheckDamConfig;
inline const Field<Cd> check_dam_fields[] = {
    {.key = "distance", .member = &Cd::distance, .unit = "m",
     .note = "gate to the upstream face", .range = non_negative, .required = true},
    {.key = "height", .member = &Cd::height, .unit = "m", .note = "normal to the bed",
     .range = positive, .required = true},
    {.key = "thickness", .member = &Cd::thickness, .unit = "m",
     .note = "along the flow; the dam spans the full width",
     .range = positive, .required = true},
};

using Fp = FlowPlaneConfig;
inline const Field<Fp> flow_plane_fields[] = {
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
  std::string_view about;  // what the section describes (the key reference's text)
  std::string title() const { return is_array ? fmt::format("[[{}]]", name) : fmt::format("[{}]", name); }
};

inline std::string vector_expected(int dimension) {
  return dimension == 3 ? "an array of 3 numbers [x, y, z]"
                        : "an array of 2 numbers [x, z] or 3 numbers [x, y, z]";
}

// What the key expects, type and range at once: "a number in [0, 90) (deg)"; the error
// messages and the key reference both say it. `with_unit` false leaves the unit out.
template <class S>
std::string expected_of(const Field<S>& f, int dimension, bool with_unit = true) {
  if (!f.expected.empty()) return std::string(f.expected);
  const std::string unit = !with_unit || f.unit.empty() ? "" : fmt::format(" ({})", f.unit);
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

// Every section, in the order of the reference; find_section: null for an unknown name.
const std::vector<SectionInfo>& sections();
const SectionInfo* find_section(std::string_view name);

// ------------------------------------------------------------------------------------------
// Hints for unknown keys: what an unknown table or key should have been.

std::string unknown_table_expected(std::string_view key);
std::string unknown_key_expected(const SectionInfo& section, std::string_view key);

// A bare TOML key: letters, digits, '_' and '-'.
bool is_bare_key(std::string_view s);

// The tables of each geometry: a scene has either [flume] or [tank].
inline constexpr std::string_view tank_tables[] = {"tank", "blocks", "gravity"};
inline constexpr std::string_view flume_tables[] = {"flume", "container", "baffles", "check_dams",
                                                    "flow_planes"};

// ------------------------------------------------------------------------------------------
// Reading: the source name, the keys set by --set, and the one-line error.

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

// Reads and validates a parsed scene (validation.cpp).
Scene read_scene(const toml::table& root, Context& c);
// Applies one --set key=value to the parsed document (overrides.cpp).
void apply_override(toml::table& root, std::string_view text, Context& c);

}  // namespace sph::scene_detail
