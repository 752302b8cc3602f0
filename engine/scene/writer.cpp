// Writing a scene back: to_toml (resolved.toml, every key with its default filled in and its
// unit and meaning as a comment; keys marked omit_default only when set), and keys_markdown
// (the reference of every key: unit, default, allowed values, meaning), from the same schema tables that reading uses.
#include "scene/schema.hpp"

#include <fmt/ranges.h>

#include <stdexcept>
#include <type_traits>

namespace sph {
namespace scene_detail {
namespace {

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

// Every key, except those marked omit_default while they hold their default (so that a key
// added with a default that changes nothing leaves resolved scenes, and the study's case ids
// hashed from them, as they were).
template <class S>
void write_fields(std::string& out, std::span<const Field<S>> fields, const S& s) {
  const S defaults{};
  for (const auto& f : fields) {
    const auto at_default = [&](auto member) {  // numbers and flags only
      if constexpr (std::is_arithmetic_v<std::remove_cvref_t<decltype(s.*member)>>) return s.*member == defaults.*member;
      else return false;
    };
    if (f.omit_default && std::visit(at_default, f.member)) continue;
    const std::string line = std::visit(
        [&](auto member) { return fmt::format("{} = {}", f.key, write_value(f, s.*member)); },
        f.member);
    std::string comment(f.unit);
    if (!f.note.empty()) comment += (comment.empty() ? "" : ", ") + std::string(f.note);
    out += fmt::format("{:<36} # {}\n", line, comment);
  }
}

// A Markdown table cell: '|' would end it.
std::string cell(std::string_view text) {
  std::string out;
  for (const char c : text) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}

// One section of the key reference: its title, what it describes, and a row per key with the
// default of a default-constructed section.
template <class S>
void write_reference(std::string& out, std::string_view name, std::span<const Field<S>> fields) {
  const SectionInfo& section = *find_section(name);
  out += fmt::format("\n## {}\n\n{}\n\n", section.title(), section.about);
  out += "| Key | Unit | Default | Allowed | Meaning |\n|---|---|---|---|---|\n";
  const S defaults{};
  for (const auto& f : fields) {
    const std::string def =
        f.required ? std::string("required")
                   : std::visit([&](auto member) { return fmt::format("`{}`", write_value(f, defaults.*member)); },
                                f.member);
    out += fmt::format("| `{}` | {} | {} | {} | {} |\n", f.key, f.unit.empty() ? "-" : f.unit, def,
                       cell(expected_of(f, 2, false)), cell(f.note));
  }
}

}  // namespace
}  // namespace scene_detail

using namespace scene_detail;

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

std::string key_unit(std::string_view key) {
  const auto parts = parse_key_path(key);
  if (!parts || parts->size() != 2) return "";
  const std::string& section = parts->front().name;
  const std::string& name = parts->back().name;
  std::string unit;
  const auto look = [&](std::string_view in, const auto& fields) {
    if (in == section)
      for (const auto& f : fields)
        if (f.key == name) unit = f.unit;
  };
  look("run", run_fields);
  look("resolution", resolution_fields);
  look("material", material_fields);
  look("numerics", numerics_fields);
  look("gravity", gravity_fields);
  look("tank", tank_fields);
  look("blocks", block_fields);
  look("gauges", gauge_fields);
  look("flume", flume_fields);
  look("container", container_fields);
  look("baffles", baffle_fields);
  look("check_dams", check_dam_fields);
  look("flow_planes", flow_plane_fields);
  return unit;
}

std::string keys_markdown() {
  std::string out =
      "<!-- Generated by `sph keys --markdown` from the scene schema (engine/scene/schema.hpp): do\n"
      "     not edit. Regenerate with: build/engine/sph keys --markdown > docs/user/scenes.md -->\n"
      "# Scene keys\n\n"
      "A scene is a TOML file of the tables below: either a [flume] scene (with [container] and\n"
      "optionally [[baffles]], [[check_dams]] and [[flow_planes]]) or a [tank] scene (with\n"
      "[[blocks]] and optionally [gravity]); [run], [resolution], [material], [numerics] and\n"
      "[[gauges]] belong to both. A key that is not marked required has the default shown.\n\n"
      "An unknown key, a value of the wrong type or out of its allowed range stops `sph run` and\n"
      "`sph check` with exit code 2 and one line naming the key, the value and what was expected.\n"
      "`sph check SCENE` also checks the keys against each other: structures on the flume and\n"
      "apart from each other, blocks inside the tank and apart, at least two particles at dx\n"
      "across every structure and block, the container's volume within what it holds, gauges\n"
      "outside the structures. A run writes resolved.toml: the scene with every default filled\n"
      "in.\n\n"
      "`--set table.key=value` overrides a key on the command line (`--set resolution.dx=0.005`,\n"
      "`--set baffles[0].height=0.1`; the index one past the last entry appends an entry).\n";
  write_reference<R>(out, "run", run_fields);
  write_reference<Res>(out, "resolution", resolution_fields);
  write_reference<M>(out, "material", material_fields);
  write_reference<N>(out, "numerics", numerics_fields);
  write_reference<Fl>(out, "flume", flume_fields);
  write_reference<Co>(out, "container", container_fields);
  write_reference<Ba>(out, "baffles", baffle_fields);
  write_reference<Cd>(out, "check_dams", check_dam_fields);
  write_reference<Fp>(out, "flow_planes", flow_plane_fields);
  write_reference<G>(out, "gravity", gravity_fields);
  write_reference<Tk>(out, "tank", tank_fields);
  write_reference<B>(out, "blocks", block_fields);
  write_reference<Ga>(out, "gauges", gauge_fields);
  return out;
}

}  // namespace sph
