#include "design.hpp"

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "error.hpp"
#include "keys.hpp"
#include "rules.hpp"

namespace study {
namespace {

std::string read_text(const std::filesystem::path& p, const std::string& what) {
  std::ifstream in(p, std::ios::binary);
  if (!in || std::filesystem::is_directory(p))
    fail(p.string(), what, fmt::format("\"{}\"", p.string()), "a readable TOML file");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

const toml::table* sub(const toml::table& root, const char* name, const std::string& source) {
  const toml::node* n = root.get(name);
  if (!n) return nullptr;
  if (!n->is_table()) fail(source, name, format_value(*n), fmt::format("a table [{}]", name));
  return n->as_table();
}

void only_keys(const toml::table& t, const std::string& prefix, std::initializer_list<const char*> keys,
               const std::string& source) {
  for (auto&& [k, v] : t) {
    bool ok = false;
    std::string list;
    for (const char* key : keys) {
      ok = ok || k.str() == key;
      list += (list.empty() ? "" : ", ") + std::string(key);
    }
    if (!ok)
      fail(source, prefix + std::string(k.str()), format_value(v), fmt::format("one of the keys {}", list));
  }
}

std::vector<Axis> read_axes(const toml::table* t, const char* table, const std::string& source) {
  std::vector<Axis> out;
  if (!t) return out;
  for (auto&& [k, v] : *t) {
    const std::string key = fmt::format("{}.\"{}\"", table, k.str());
    if (!parse_key(k.str())) fail(source, key, format_value(v), "a dotted scene key such as material.friction_angle");
    const toml::array* a = v.as_array();
    if (!a) fail(source, key, format_value(v), "an array of values, e.g. [0.08, 0.12]");
    if (a->empty()) fail(source, key, "[]", "a non-empty array of values");
    out.push_back({std::string(k.str()), *a});
  }
  return out;
}

int read_int(const toml::table& t, const char* k, int lo, const std::string& source, const char* table = "run") {
  const toml::node* n = t.get(k);
  const auto v = n ? n->value_exact<std::int64_t>() : std::nullopt;
  if (!v || *v < lo) fail(source, fmt::format("{}.{}", table, k), format_value(*n), fmt::format("an integer >= {}", lo));
  return static_cast<int>(*v);
}

}  // namespace

std::vector<std::string> Design::axis_keys() const {
  std::vector<std::string> out;
  if (scene_paths.size() > 1) out.push_back("scene");
  for (const auto& a : sweep) out.push_back(a.key);
  for (const auto& a : zip) out.push_back(a.key);
  return out;
}

Design parse_design(const std::string& text, const std::string& source,
                    const std::filesystem::path& design_dir) {
  Design d;
  d.source = source;
  d.text = text;
  toml::table root;
  try {
    root = toml::parse(std::string_view(text), std::string_view(source));
  } catch (const toml::parse_error& e) {
    throw DesignError(fmt::format("{}: line {}, column {}: expected valid TOML ({})", source,
                                  e.source().begin.line, e.source().begin.column, e.description()));
  }
  only_keys(root, "", {"study", "set", "sweep", "zip", "rules", "eq34", "run", "report", "replicas"}, source);

  const toml::table* st = sub(root, "study", source);
  if (!st) fail(source, "study", "(missing)", "a [study] table with name and scene");
  only_keys(*st, "study.", {"name", "scene", "description"}, source);
  const auto name = st->get("name") ? st->get("name")->value_exact<std::string>() : std::nullopt;
  const bool name_ok = name && !name->empty() && std::all_of(name->begin(), name->end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_';
  });
  if (!name_ok)
    fail(source, "study.name", st->get("name") ? format_value(*st->get("name")) : "(missing)",
         "a name of lower-case letters, digits, '-' and '_'");
  d.name = *name;
  // One base scene, or several: then every case runs on each, and `scene` is the first axis.
  const toml::node* scene_node = st->get("scene");
  const auto bad_scene = [&]() {
    fail(source, "study.scene", scene_node ? format_value(*scene_node) : "(missing)",
         "a scene file path relative to the design's folder, or an array of distinct paths");
  };
  if (const toml::array* list = scene_node ? scene_node->as_array() : nullptr) {
    if (list->empty()) bad_scene();
    for (const auto& e : *list) {
      const auto v = e.value_exact<std::string>();
      if (!v || v->empty() || std::find(d.scene_names.begin(), d.scene_names.end(), *v) != d.scene_names.end()) bad_scene();
      d.scene_names.push_back(*v);
    }
  } else {
    const auto v = scene_node ? scene_node->value_exact<std::string>() : std::nullopt;
    if (!v || v->empty()) bad_scene();
    d.scene_names.push_back(*v);
  }
  for (const auto& n : d.scene_names) d.scene_paths.push_back(design_dir / n);
  d.scene_path = d.scene_paths.front();
  if (const toml::node* n = st->get("description")) {
    const auto s = n->value_exact<std::string>();
    if (!s) fail(source, "study.description", format_value(*n), "a string");
    d.description = *s;
  }

  if (const toml::table* t = sub(root, "set", source)) {
    for (auto&& [k, v] : *t)
      if (!parse_key(k.str()))
        fail(source, fmt::format("set.\"{}\"", k.str()), format_value(v), "a dotted scene key such as resolution.dx");
    d.set = *t;
  }
  d.sweep = read_axes(sub(root, "sweep", source), "sweep", source);
  d.zip = read_axes(sub(root, "zip", source), "zip", source);
  for (const auto& a : d.zip)
    if (a.values.size() != d.zip.front().values.size())
      fail(source, fmt::format("zip.\"{}\"", a.key), format_value(a.values),
           fmt::format("{} values, as many as zip.\"{}\"", d.zip.front().values.size(), d.zip.front().key));
  std::set<std::string> seen;
  for (const auto& a : d.sweep) seen.insert(a.key);
  for (const auto& a : d.zip)
    if (!seen.insert(a.key).second)
      fail(source, fmt::format("zip.\"{}\"", a.key), format_value(a.values), "a key that is not also a sweep axis");
  for (auto&& [k, v] : d.set)
    if (seen.count(std::string(k.str())))
      fail(source, fmt::format("set.\"{}\"", k.str()), format_value(v), "a key that is not also swept");

  if (const toml::table* t = sub(root, "rules", source)) {
    only_keys(*t, "rules.", {"row_spacing", "check_dam_spacing"}, source);
    d.rules = *t;
  }
  if (const toml::table* t = sub(root, "eq34", source)) {
    only_keys(*t, "eq34.", {"alpha", "beta"}, source);
    const toml::array* a = t->get("alpha") ? t->get("alpha")->as_array() : nullptr;
    if (a)
      for (auto& x : *a)
        if (auto v = as_number(&x); v && *v > 0) d.eq34_alpha.push_back(*v);
    if (!a || d.eq34_alpha.size() != 2 || !(d.eq34_alpha[0] <= d.eq34_alpha[1]))
      fail(source, "eq34.alpha", t->get("alpha") ? format_value(*t->get("alpha")) : "(missing)",
           "[alpha_min, alpha_max], two numbers > 0 in increasing order");
    if (const toml::node* b = t->get("beta")) {
      const auto v = as_number(b);
      if (!v || !(*v > 0 && *v <= 90)) fail(source, "eq34.beta", format_value(*b), "a number in (0, 90] (deg)");
      d.eq34_beta = *v;
    }
  }
  if (const toml::table* t = sub(root, "run", source)) {
    only_keys(*t, "run.", {"ranks", "jobs", "threads", "timeout"}, source);
    if (t->get("ranks")) d.ranks = read_int(*t, "ranks", 1, source);
    if (t->get("jobs")) d.jobs = read_int(*t, "jobs", 1, source);
    if (t->get("threads")) d.threads = read_int(*t, "threads", 1, source);
    if (const toml::node* n = t->get("timeout")) {
      const auto v = as_number(n);
      if (!v || !(*v > 0)) fail(source, "run.timeout", format_value(*n), "a number > 0 (s of wall time per case)");
      d.timeout_s = *v;
    }
  }
  if (const toml::table* t = sub(root, "report", source)) {
    if (const toml::node* n = t->get("overflow_fraction"))
      fail(source, "report.overflow_fraction", format_value(*n),
           "the key removed (the paper's ratio tests overtopping by the upstream depth, d >= H, since 25 Dec 2026); "
           "delete it, then run `study run DESIGN` once to record the design (finished cases are skipped)");
    only_keys(*t, "report.", {"critical_tolerance"}, source);
    if (const toml::node* n = t->get("critical_tolerance")) {
      const auto v = as_number(n);
      if (!v || !(*v > 0 && *v < 1))
        fail(source, "report.critical_tolerance", format_value(*n),
             "a number in (0, 1): the relative run-out change counted as still falling");
      d.critical_tolerance = *v;
    }
  }
  if (const toml::table* t = sub(root, "replicas", source)) {
    only_keys(*t, "replicas.", {"count", "jitter"}, source);
    if (t->get("count")) d.replicas = read_int(*t, "count", 1, source, "replicas");
    if (const toml::node* n = t->get("jitter")) {
      const auto v = as_number(n);
      if (!v || !(*v > 0 && *v <= 0.25))
        fail(source, "replicas.jitter", format_value(*n), "a number in (0, 0.25] (a fraction of resolution.dx)");
      d.replica_jitter = *v;
    }
    for (const char* key : {"resolution.jitter", "resolution.seed"}) {
      const bool swept = std::any_of(d.sweep.begin(), d.sweep.end(), [&](const Axis& a) { return a.key == key; }) ||
                         std::any_of(d.zip.begin(), d.zip.end(), [&](const Axis& a) { return a.key == key; });
      if (d.set.contains(key) || swept)
        fail(source, key, d.set.contains(key) ? format_value(*d.set.get(key)) : "(swept)",
             "no value: [replicas] sets it for each replica");
    }
  }
  return d;
}

Design load_design(const std::filesystem::path& path) {
  return parse_design(read_text(path, "design"), path.string(), path.parent_path());
}

std::filesystem::path find_design(const std::string& name, const std::filesystem::path& project) {
  namespace fs = std::filesystem;
  const fs::path p(name);
  if (fs::exists(p)) return p;
  std::vector<fs::path> roots{"."};
  std::error_code ec;
  for (fs::path up = fs::current_path(ec).parent_path(); !ec && !up.empty(); up = up.parent_path()) {
    if (fs::is_directory(up / "designs")) {
      roots.push_back(up);
      break;
    }
    if (up == up.root_path()) break;
  }
  if (!project.empty()) roots.push_back(project);
  std::string looked = p.string();
  for (const auto& root : roots) {
    for (const auto& candidate : {root / "designs" / name, root / "designs" / (name + ".toml")})
      if (fs::is_regular_file(candidate)) return candidate;
    looked += fmt::format(", {}", (root / "designs" / (name + "[.toml]")).lexically_normal().string());
  }
  fail(name, "design", fmt::format("\"{}\"", name), fmt::format("a design file, or a name in designs/ (looked for {})", looked));
}

std::string CaseSpec::params_json() const {
  std::string out = "{";
  for (std::size_t i = 0; i < params.size(); ++i) {
    const toml::node& v = params[i].value();
    std::string value = format_value(v);
    if (v.is_table() || v.is_array()) value = fmt::format("\"{}\"", value);  // JSON keeps TOML text
    else if (v.is_string()) {
      std::string esc = "\"";
      const std::string text = *v.value<std::string>();  // a named copy: the optional is a temporary
      for (char c : text) esc += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
      value = esc + "\"";
    }
    out += fmt::format("{}\"{}\": {}", i ? ", " : "", params[i].key, value);
  }
  return out + "}";
}

std::vector<CaseSpec> expand(const Design& d, const toml::table& base) {
  toml::table scene = base;
  for (auto&& [k, v] : d.set)
    if (!set_key(scene, k.str(), v))
      fail(d.source, fmt::format("set.\"{}\"", k.str()), format_value(v),
           fmt::format("a key of the scene {}", d.scene_path.string()));

  // Every axis is checked once against the scene (or the rules) before the product is built.
  const auto check_axis = [&](const Axis& a, const char* table) {
    toml::table probe = scene;
    toml::table rules = d.rules;
    const bool ok = a.key.starts_with("rules.")
                        ? (a.key.find('.', 6) == std::string::npos ||
                           !find_key(rules, a.key.substr(6)).empty())
                        : set_key(probe, a.key, *a.values.get(0));
    if (!ok)
      fail(d.source, fmt::format("{}.\"{}\"", table, a.key), format_value(a.values),
           a.key.starts_with("rules.") ? "a rule given in [rules]"
                                       : fmt::format("a key of the scene {}", d.scene_path.string()));
  };
  for (const auto& a : d.sweep) check_axis(a, "sweep");
  for (const auto& a : d.zip) check_axis(a, "zip");

  std::size_t n_sweep = 1;
  for (const auto& a : d.sweep) n_sweep *= a.values.size();
  const std::size_t n_zip = d.zip.empty() ? 1 : d.zip.front().values.size();

  std::vector<CaseSpec> out;
  for (std::size_t i = 0; i < n_sweep; ++i) {
    for (std::size_t j = 0; j < n_zip; ++j) {
      CaseSpec c;
      c.scene = scene;
      toml::table rules = d.rules;
      std::vector<std::pair<const Axis*, std::size_t>> picks;
      std::size_t rest = i;  // the last sweep axis varies fastest
      for (std::size_t a = d.sweep.size(); a-- > 0;) {
        picks.insert(picks.begin(), {&d.sweep[a], rest % d.sweep[a].values.size()});
        rest /= d.sweep[a].values.size();
      }
      for (const auto& a : d.zip) picks.push_back({&a, j});
      for (const auto& [axis, idx] : picks) {
        const toml::node& v = *axis->values.get(idx);
        if (axis->key.starts_with("rules.")) {
          const std::string rk = axis->key.substr(6);
          if (!set_key(rules, rk, v)) rules.insert_or_assign(rk, v);
        } else {
          set_key(c.scene, axis->key, v);
        }
        CaseSpec::Param p{axis->key, {}};
        p.holder.push_back(v);
        c.params.push_back(std::move(p));
      }
      apply_rules(c.scene, rules, d.source);
      out.push_back(std::move(c));
    }
  }
  return out;
}

}  // namespace study

namespace study {
namespace {
bool has_rows(const toml::table& scene, const char* name) {
  const toml::node* n = scene.get(name);
  return n && n->as_array() && !n->as_array()->empty();
}
}  // namespace

std::optional<toml::table> companion_scene(const toml::table& scene, std::string& gauge) {
  if (!has_rows(scene, "baffles") && !has_rows(scene, "check_dams")) return std::nullopt;
  std::optional<double> first;
  for (const char* name : {"baffles", "check_dams"})
    if (const toml::node* n = scene.get(name); n && n->as_array())
      for (const auto& row : *n->as_array())
        if (const auto d = row.as_table() ? as_number(row.as_table()->get("distance")) : std::nullopt)
          first = first ? std::min(*first, *d) : *d;
  toml::table c = scene;
  c.erase("baffles");
  c.erase("check_dams");
  gauge = "eq34";
  if (!first) return c;
  toml::array* gauges = c.get("gauges") ? c.get("gauges")->as_array() : nullptr;
  if (gauges)
    for (const auto& g : *gauges)
      if (const toml::table* t = g.as_table())
        if (const auto d = as_number(t->get("distance")); d && std::abs(*d - *first) < 1e-9)
          if (const auto nm = t->get("name") ? t->get("name")->value<std::string>() : std::nullopt) {
            gauge = *nm;
            return c;
          }
  if (!gauges) {
    c.insert("gauges", toml::array{});
    gauges = c.get("gauges")->as_array();
  }
  gauges->push_back(toml::table{{"name", "eq34"}, {"distance", *first}});
  return c;
}

std::optional<double> structure_width(const toml::table& scene) {
  if (has_rows(scene, "baffles"))
    return as_number(scene.get("baffles")->as_array()->get(0)->as_table()->get("width"));
  if (has_rows(scene, "check_dams")) {
    const toml::node* f = scene.get("flume");
    return f && f->as_table() ? as_number(f->as_table()->get("width")) : std::nullopt;
  }
  return std::nullopt;
}

}  // namespace study
