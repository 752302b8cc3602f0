#include "keys.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <type_traits>

#include <fmt/format.h>

namespace study {
namespace {

void collect(toml::node* node, const std::vector<KeyPart>& parts, std::size_t at,
             std::vector<toml::node*>& out) {
  if (!node) return;
  if (at == parts.size()) {
    out.push_back(node);
    return;
  }
  toml::table* t = node->as_table();
  if (!t) return;
  toml::node* child = t->get(parts[at].name);
  if (!child) return;
  if (toml::array* a = child->as_array(); a && a->is_array_of_tables()) {
    if (parts[at].index) {
      if (*parts[at].index < a->size()) collect(a->get(*parts[at].index), parts, at + 1, out);
      return;
    }
    if (at + 1 == parts.size()) {  // the whole array is the value
      out.push_back(child);
      return;
    }
    const std::size_t before = out.size();
    for (std::size_t i = 0; i < a->size(); ++i) collect(a->get(i), parts, at + 1, out);
    // "rows.key" addresses every row; a row without the key makes the key missing.
    if (out.size() - before != a->size()) out.resize(before);
    return;
  }
  if (parts[at].index) return;
  collect(child, parts, at + 1, out);
}

}  // namespace

std::vector<toml::node*> find_key(toml::table& root, std::string_view key) {
  std::vector<toml::node*> out;
  const auto parts = parse_key(key);
  if (!parts) return out;
  collect(&root, *parts, 0, out);
  return out;
}

bool set_key(toml::table& root, std::string_view key, const toml::node& value) {
  const auto parts = parse_key(key);
  if (!parts) return false;
  // Collect the parent tables and replace the leaf in each.
  std::vector<KeyPart> parent(parts->begin(), parts->end() - 1);
  std::vector<toml::node*> leaves = find_key(root, key);
  if (leaves.empty()) return false;
  std::vector<toml::node*> parents;
  if (parent.empty()) parents.push_back(&root);
  else collect(&root, parent, 0, parents);
  // "rows.key": the parent of a per-row key is each row.
  std::vector<toml::table*> tables;
  for (toml::node* p : parents) {
    if (toml::table* t = p->as_table()) tables.push_back(t);
    else if (toml::array* a = p->as_array())
      for (auto& row : *a)
        if (toml::table* t = row.as_table()) tables.push_back(t);
  }
  const std::string& leaf = parts->back().name;
  for (toml::table* t : tables) {
    if (!t->get(leaf)) return false;
    if (parts->back().index) {
      toml::array* a = t->get(leaf)->as_array();
      if (!a || *parts->back().index >= a->size()) return false;
      a->replace(a->begin() + static_cast<std::ptrdiff_t>(*parts->back().index), value);
    } else {
      t->insert_or_assign(leaf, value);
    }
  }
  return true;
}

std::string format_value(const toml::node& node) {
  std::string out;
  node.visit([&](auto&& v) {
    using T = std::remove_cvref_t<decltype(v)>;
    if constexpr (std::is_same_v<T, toml::table>) {
      out = "{";
      bool first = true;
      for (auto&& [k, x] : v) {
        out += fmt::format("{}{} = {}", first ? "" : ", ", k.str(), format_value(x));
        first = false;
      }
      out += "}";
    } else if constexpr (std::is_same_v<T, toml::array>) {
      out = "[";
      for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + format_value(*v.get(i));
      out += "]";
    } else if constexpr (std::is_same_v<T, toml::value<std::string>>) {
      out = fmt::format("\"{}\"", v.get());
    } else if constexpr (std::is_same_v<T, toml::value<double>>) {
      const double d = v.get();
      out = fmt::format("{}", d);
      if (std::isfinite(d) && out.find_first_of(".eE") == std::string::npos) out += ".0";
    } else if constexpr (std::is_same_v<T, toml::value<bool>>) {
      out = v.get() ? "true" : "false";
    } else if constexpr (std::is_same_v<T, toml::value<std::int64_t>>) {
      out = fmt::format("{}", v.get());
    } else {
      std::ostringstream os;
      os << v;
      out = os.str();
    }
  });
  return out;
}

std::optional<double> as_number(const toml::node* node) {
  if (!node) return std::nullopt;
  if (auto d = node->value_exact<double>()) return *d;
  if (auto i = node->value_exact<std::int64_t>()) return static_cast<double>(*i);
  return std::nullopt;
}

}  // namespace study
