// Writing a scene back: to_toml (resolved.toml, every key with its default filled in and its
// unit and meaning as a comment), from the same schema tables that reading uses.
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

}  // namespace sph
