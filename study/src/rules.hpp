#pragma once
// Design rules: pure functions of numbers (no I/O), and their application to a scene table.
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

namespace study {

// Eq. 35 (Van Dine 1996): spacing L = H / ((1 - n) tan theta) between check dam k and dam
// k+1, with H dam k's height (m), n the ratio of the deposit slope to the channel slope
// (0 <= n < 1) and theta the channel slope (deg). The formula as stated: 0.984 m for H = 0.12 m,
// n = 3/4, theta = 26 deg; the paper's printed 0.66 m is H = 0.08 m, the dam's thickness.
double van_dine_spacing(double height, double n, double slope_deg);

// Eq. 34 (GEO Report 270): F = alpha rho v^2 sin(beta) h w, in N, with rho in
// kg/m3, v in m/s, beta in deg, h and w in m.
double eq34_force(double alpha, double density, double velocity, double beta_deg, double depth,
                  double width);

// A baffle row's total in summary.toml ("row1": structure.row1.peak_force_n, the sum over its
// baffles), as against a single structure ("row1.b2", "dam1").
bool is_row_total(std::string_view structure);

// The largest structure.NAME.peak_force_n of a single structure (a baffle or a dam), leaving out
// the row totals: Eq. 34 with w = one baffle's width is the load on one baffle (the paper's
// 10.9 N on a first-row baffle against 13.8-68.8 N). nullopt without structures.
std::optional<double> single_structure_peak_force(const std::map<std::string, double>& metrics);

// Distances of rows placed by a constant spacing: row k at first + k * spacing.
std::vector<double> row_distances(double first, double spacing, std::size_t rows);

// Distances of check dams under Van Dine: dam k+1 at dam k + van_dine_spacing(H_k, n, theta).
std::vector<double> van_dine_distances(double first, const std::vector<double>& heights, double n,
                                       double slope_deg);

// The [rules] of one case applied to a scene table (rules.row_spacing, rules.check_dam_spacing
// as a number or as {rule = "van-dine", n = ...}). `source` names the design in errors; a rule
// that cannot apply (no rows, one dam, no flume slope) throws DesignError naming the rule.
void apply_rules(toml::table& scene, const toml::table& rules, const std::string& source);

}  // namespace study
