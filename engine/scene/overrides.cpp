// --set overrides: key=value pairs applied to the parsed document before it is read, each
// checked against the schema's sections and keys; and the parser of dotted key paths.
#include "scene/schema.hpp"

#include <algorithm>
#include <optional>

namespace sph {
namespace scene_detail {
namespace {

std::string_view trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

bool is_bare_word(std::string_view s) {
  return is_bare_key(s) && ((s[0] >= 'a' && s[0] <= 'z') || (s[0] >= 'A' && s[0] <= 'Z'));
}

}  // namespace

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

}  // namespace scene_detail

using namespace scene_detail;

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
