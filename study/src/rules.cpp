#include "rules.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "error.hpp"
#include "keys.hpp"

namespace study {
namespace {

double radians(double deg) { return deg * std::numbers::pi / 180.0; }

toml::array* rows_of(toml::table& scene, const char* name) {
  toml::node* n = scene.get(name);
  return n ? n->as_array() : nullptr;
}

double number_at(toml::table& row, const char* key, const std::string& source,
                 const std::string& rule_key, const std::string& row_name) {
  const auto v = as_number(row.get(key));
  if (!v)
    fail(source, rule_key, "(scene)", fmt::format("a scene whose {} has a number {}", row_name, key));
  return *v;
}

}  // namespace

double van_dine_spacing(double height, double n, double slope_deg) {
  return height / ((1.0 - n) * std::tan(radians(slope_deg)));
}

double eq34_force(double alpha, double density, double velocity, double beta_deg, double depth,
                  double width) {
  return alpha * density * velocity * velocity * std::sin(radians(beta_deg)) * depth * width;
}

std::vector<double> row_distances(double first, double spacing, std::size_t rows) {
  std::vector<double> out(rows);
  for (std::size_t k = 0; k < rows; ++k) out[k] = first + static_cast<double>(k) * spacing;
  return out;
}

std::vector<double> van_dine_distances(double first, const std::vector<double>& heights, double n,
                                       double slope_deg) {
  std::vector<double> out(heights.size());
  if (heights.empty()) return out;
  out[0] = first;
  for (std::size_t k = 0; k + 1 < heights.size(); ++k)
    out[k + 1] = out[k] + van_dine_spacing(heights[k], n, slope_deg);
  return out;
}

void apply_rules(toml::table& scene, const toml::table& rules, const std::string& source) {
  for (auto&& [k, v] : rules) {
    const std::string key = "rules." + std::string(k.str());
    if (k.str() == "row_spacing") {
      const auto spacing = as_number(&v);
      if (!spacing || !(*spacing > 0)) fail(source, key, format_value(v), "a number > 0 (m)");
      toml::array* rows = rows_of(scene, "baffles");
      if (!rows || rows->size() < 2)
        fail(source, key, format_value(v),
             fmt::format("a scene with at least 2 [[baffles]] rows to space (it has {})",
                         rows ? rows->size() : 0));
      const double first = number_at(*rows->get(0)->as_table(), "distance", source, key, "baffles[0]");
      const auto d = row_distances(first, *spacing, rows->size());
      for (std::size_t i = 0; i < rows->size(); ++i)
        rows->get(i)->as_table()->insert_or_assign("distance", d[i]);
    } else if (k.str() == "check_dam_spacing") {
      toml::array* dams = rows_of(scene, "check_dams");
      const std::string text = format_value(v);
      if (!dams || dams->size() < 2)
        fail(source, key, text,
             fmt::format("a scene with at least 2 [[check_dams]] to space (it has {})",
                         dams ? dams->size() : 0));
      std::vector<double> heights;
      for (std::size_t i = 0; i < dams->size(); ++i)
        heights.push_back(number_at(*dams->get(i)->as_table(), "height", source, key,
                                    fmt::format("check_dams[{}]", i)));
      const double first = number_at(*dams->get(0)->as_table(), "distance", source, key, "check_dams[0]");
      std::vector<double> d;
      if (const auto spacing = as_number(&v)) {
        if (!(*spacing > 0)) fail(source, key, text, "a number > 0 (m) or {rule = \"van-dine\", n = ...}");
        d = row_distances(first, *spacing, dams->size());
      } else if (const toml::table* t = v.as_table()) {
        for (auto&& [rk, rv] : *t)
          if (rk.str() != "rule" && rk.str() != "n")
            fail(source, key + "." + std::string(rk.str()), format_value(rv), "one of the keys rule, n");
        const auto rule = t->get("rule") ? t->get("rule")->value_exact<std::string>() : std::nullopt;
        if (rule != "van-dine")
          fail(source, key + ".rule", t->get("rule") ? format_value(*t->get("rule")) : "(missing)",
               "\"van-dine\"");
        const auto n = as_number(t->get("n"));
        if (!n || !(*n >= 0 && *n < 1))
          fail(source, key + ".n", t->get("n") ? format_value(*t->get("n")) : "(missing)",
               "a number in [0, 1): the deposit slope over the channel slope");
        toml::table* flume = scene.get("flume") ? scene.get("flume")->as_table() : nullptr;
        const auto slope = flume ? as_number(flume->get("slope")) : std::nullopt;
        if (!slope || !(*slope > 0 && *slope < 90))
          fail(source, key, text, "a scene with a [flume] slope in (0, 90) deg for the Van Dine rule");
        d = van_dine_distances(first, heights, *n, *slope);
      } else {
        fail(source, key, text, "a number > 0 (m) or {rule = \"van-dine\", n = ...}");
      }
      for (std::size_t i = 0; i < dams->size(); ++i)
        dams->get(i)->as_table()->insert_or_assign("distance", d[i]);
    } else {
      fail(source, key, format_value(v), "one of the rules row_spacing, check_dam_spacing");
    }
  }
}

bool is_row_total(std::string_view structure) {
  return structure.size() > 3 && structure.starts_with("row") &&
         std::all_of(structure.begin() + 3, structure.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::optional<double> single_structure_peak_force(const std::map<std::string, double>& metrics) {
  std::optional<double> out;
  constexpr std::string_view head = "structure.", tail = ".peak_force_n";
  for (const auto& [k, v] : metrics) {
    if (!k.starts_with(head) || !k.ends_with(tail) || k.size() <= head.size() + tail.size()) continue;
    if (is_row_total(std::string_view(k).substr(head.size(), k.size() - head.size() - tail.size()))) continue;
    out = out ? std::max(*out, v) : v;
  }
  return out;
}

}  // namespace study
