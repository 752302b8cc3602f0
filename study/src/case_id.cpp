#include "case_id.hpp"

#include <cstdint>

#include <fmt/format.h>

#include "error.hpp"
#include "keys.hpp"
#include "scene/scene.hpp"

namespace study {
namespace {

void write_table(std::string& out, const toml::table& t, const std::string& prefix) {
  // Values first, then sub-tables, then arrays of tables: the order TOML needs.
  for (auto&& [k, v] : t) {
    const bool rows = v.is_array() && v.as_array()->is_array_of_tables() && !v.as_array()->empty();
    if (!v.is_table() && !rows) out += fmt::format("{} = {}\n", k.str(), format_value(v));
  }
  for (auto&& [k, v] : t)
    if (v.is_table()) {
      const std::string name = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      out += fmt::format("\n[{}]\n", name);
      write_table(out, *v.as_table(), name);
    }
  for (auto&& [k, v] : t)
    if (v.is_array() && v.as_array()->is_array_of_tables() && !v.as_array()->empty()) {
      const std::string name = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      for (const auto& row : *v.as_array()) {
        out += fmt::format("\n[[{}]]\n", name);
        write_table(out, *row.as_table(), name);
      }
    }
}

}  // namespace

std::string canonical_toml(const toml::table& table) {
  std::string out;
  write_table(out, table, "");
  return out;
}

std::string case_id(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (const unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return fmt::format("{:016x}", h).substr(0, 12);
}

toml::table resolve_with_engine(const std::string& scene_text, const std::string& source) {
  try {
    const sph::Scene scene = sph::parse_scene(scene_text, {}, source);
    return toml::parse(sph::to_toml(scene));
  } catch (const sph::InputError& e) {
    throw DesignError(e.what());
  }
}

}  // namespace study
