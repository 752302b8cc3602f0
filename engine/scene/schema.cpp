// The scene schema's shared pieces: formatting of values, the list of sections, and the hints
// for unknown tables and keys.
#include "scene/schema.hpp"

#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <type_traits>

namespace sph::scene_detail {

// ------------------------------------------------------------------------------------------
// Formatting of values (error messages and to_toml).

std::string format_double(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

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

std::string one_line(std::string_view s, std::size_t max_chars) {
  std::string out;
  for (const char c : s) out += (c == '\n' || c == '\r') ? ' ' : c;
  if (out.size() > max_chars) out = out.substr(0, max_chars - 3) + "...";
  return out;
}

std::string join(std::span<const std::string_view> items, std::string_view sep,
                 std::string_view before, std::string_view after) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i)
    out += fmt::format("{}{}{}{}", i ? sep : "", before, items[i], after);
  return out;
}

const std::vector<SectionInfo>& sections() {
  static const std::vector<SectionInfo> all = {
      {"run", false, keys_of<R>(run_fields),
       "What to run: the model, how long, and how often to write (a [flume] scene is 3D unless "
       "it sets dimension; model = \"auto\" reduces it to what the scene needs)."},
      {"resolution", false, keys_of<Res>(resolution_fields),
       "The particle spacing and the smoothing length."},
      {"material", false, keys_of<M>(material_fields),
       "The flowing material: modified Bingham with a Mohr-Coulomb yield stress (granular, "
       "Eq. 20), or Newtonian."},
      {"numerics", false, keys_of<N>(numerics_fields),
       "Parameters of the scheme; the equations are the paper's."},
      {"gravity", false, keys_of<G>(gravity_fields),
       "Gravity of a [tank] scene (a [flume] scene tilts it by the slope)."},
      {"tank", false, keys_of<Tk>(tank_fields),
       "A box x in [0, length], y in [0, width], z in [0, height], with the material in "
       "[[blocks]]; a scene has either [tank] or [flume]."},
      {"blocks", true, keys_of<B>(block_fields),
       "The material of a [tank] scene: boxes filled with particles at spacing dx (at least "
       "one; they must not overlap)."},
      {"gauges", true, keys_of<Ga>(gauge_fields),
       "Depth gauges: the flow depth, the front arrival and its speed at a distance, in "
       "series.h5 and summary.toml."},
      {"flume", false, keys_of<Fl>(flume_fields),
       "The flume, in its own frame: x downslope from the container gate, y across, z normal "
       "to the bed; at x = length it meets a horizontal run-out region."},
      {"container", false, keys_of<Co>(container_fields),
       "The box upstream of the gate (x in [-length, 0]) that holds the material; its free "
       "surface is horizontal."},
      {"baffles", true, keys_of<Ba>(baffle_fields),
       "One row of baffles: boxes standing normal to the bed, upstream face at distance, one "
       "per entry of centres."},
      {"check_dams", true, keys_of<Cd>(check_dam_fields),
       "A check dam: a wall across the whole width, standing normal to the bed."},
      {"flow_planes", true, keys_of<Fp>(flow_plane_fields),
       "Planes across the flume that measure the flow through them: rate and volume, in "
       "series.h5 and summary.toml."},
  };
  return all;
}

const SectionInfo* find_section(std::string_view name) {
  for (const auto& s : sections())
    if (s.name == name) return &s;
  return nullptr;
}

bool is_bare_key(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char ch) {
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
           ch == '_' || ch == '-';
  });
}

// ------------------------------------------------------------------------------------------
// Hints for unknown keys.

}  // namespace sph::scene_detail

namespace sph {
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
}  // namespace sph

namespace sph::scene_detail {
namespace {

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

}  // namespace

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

}  // namespace sph::scene_detail
