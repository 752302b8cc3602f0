// study's pure parts: design expansion, the rules (Van Dine, row spacing), Eq. 34, case ids,
// bad designs, Eq. 34 companions, the critical height, Richardson/GCI, the pressure profile and
// the pictures (snapshots read back, the floor unfolded, the deposit binned). Flume scenes are
// built here as TOML tables: the rules act on tables, whether or not sph can run them yet.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <fstream>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "case_id.hpp"
#include "design.hpp"
#include "io/output.hpp"
#include "error.hpp"
#include "keys.hpp"
#include "pictures.hpp"
#include "report.hpp"
#include "rules.hpp"
#include "study.hpp"

using namespace study;

namespace {

// The paper's flume with three baffle rows and two check dams.
const char* flume_scene = R"(
[run]
dimension = 3
[material]
density = 1680.0
friction_angle = 27.5
[resolution]
dx = 0.01
[flume]
slope = 26.0
length = 5.0
width = 0.2
[[baffles]]
distance = 0.8
height = 0.12
width = 0.02
thickness = 0.02
centres = [0.05, 0.15]
[[baffles]]
distance = 0.9
height = 0.12
width = 0.02
thickness = 0.02
centres = [0.1]
[[baffles]]
distance = 1.0
height = 0.12
width = 0.02
thickness = 0.02
centres = [0.05, 0.15]
[[gauges]]
name = "g1"
distance = 0.78
)";

const char* dam_scene = R"(
[material]
density = 1680.0
[flume]
slope = 26.0
width = 0.2
[[check_dams]]
distance = 0.8
height = 0.12
thickness = 0.08
[[check_dams]]
distance = 1.5
height = 0.12
thickness = 0.08
)";

Design design(const std::string& body) {
  return parse_design("[study]\nname = \"t\"\nscene = \"s.toml\"\n" + body, "t.toml", ".");
}

// The DesignError message of `f`, or "" when it does not throw.
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const DesignError& e) {
    return e.what();
  }
  return "";
}

double distance(const toml::table& scene, const char* rows, std::size_t i) {
  return *as_number(scene.get(rows)->as_array()->get(i)->as_table()->get("distance"));
}

}  // namespace

TEST(StudyRules, VanDineMatchesTheErrata) {
  EXPECT_NEAR(van_dine_spacing(0.12, 0.75, 26.0), 0.984, 0.0005);
  EXPECT_NEAR(van_dine_spacing(0.12, 0.5, 26.0), 0.492, 0.0005);
  EXPECT_NEAR(van_dine_spacing(0.12, 2.0 / 3.0, 26.0), 0.738, 0.0005);
  // The paper's printed 0.66 m is the formula with H = 0.08 m, the dam's thickness.
  EXPECT_NEAR(van_dine_spacing(0.08, 0.75, 26.0), 0.656, 0.0005);
  const auto d = van_dine_distances(0.8, {0.12, 0.10, 0.12}, 0.75, 26.0);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_DOUBLE_EQ(d[0], 0.8);
  EXPECT_NEAR(d[1], 0.8 + 0.984, 0.0005);
  EXPECT_NEAR(d[2] - d[1], 0.10 / (0.25 * std::tan(26.0 * M_PI / 180)), 1e-12);  // dam k's height sets k -> k+1
}

TEST(StudyRules, Eq34MatchesThePaper) {
  EXPECT_NEAR(eq34_force(0.5, 1680, 3.2, 90, 0.08, 0.02), 13.76, 0.01);
  EXPECT_NEAR(eq34_force(2.5, 1680, 3.2, 90, 0.08, 0.02), 68.81, 0.01);
  EXPECT_NEAR(eq34_force(2.5, 1680, 3.2, 30, 0.08, 0.02), 68.81 / 2, 0.01);  // sin(beta)
  EXPECT_NEAR(eq34_force(1.0, 1680, 6.4, 90, 0.08, 0.02), 4 * eq34_force(1.0, 1680, 3.2, 90, 0.08, 0.02), 1e-9);  // v squared
}

TEST(StudyRules, RowSpacingOnAFlumeTable) {
  toml::table s = toml::parse(flume_scene);
  apply_rules(s, toml::parse("row_spacing = 0.25"), "t.toml");
  EXPECT_DOUBLE_EQ(distance(s, "baffles", 0), 0.8);
  EXPECT_DOUBLE_EQ(distance(s, "baffles", 1), 1.05);
  EXPECT_DOUBLE_EQ(distance(s, "baffles", 2), 1.3);
}

TEST(StudyRules, VanDineOnAFlumeTable) {
  toml::table s = toml::parse(dam_scene);
  apply_rules(s, toml::parse("check_dam_spacing = { rule = \"van-dine\", n = 0.75 }"), "t.toml");
  EXPECT_DOUBLE_EQ(distance(s, "check_dams", 0), 0.8);
  EXPECT_NEAR(distance(s, "check_dams", 1), 0.8 + 0.984, 0.0005);
  toml::table e = toml::parse(dam_scene);
  apply_rules(e, toml::parse("check_dam_spacing = 0.7"), "t.toml");
  EXPECT_NEAR(distance(e, "check_dams", 1), 1.5, 1e-12);
}

TEST(StudyRules, RulesThatCannotApplyNameTheRule) {
  toml::table one = toml::parse(dam_scene);
  one.get("check_dams")->as_array()->erase(one.get("check_dams")->as_array()->begin() + 1);
  const std::string e = error_of([&] {
    apply_rules(one, toml::parse("check_dam_spacing = { rule = \"van-dine\", n = 0.75 }"), "t.toml");
  });
  EXPECT_NE(e.find("t.toml: rules.check_dam_spacing = "), std::string::npos) << e;
  EXPECT_NE(e.find("at least 2 [[check_dams]]"), std::string::npos) << e;
  toml::table no_baffles = toml::parse(dam_scene);
  EXPECT_NE(error_of([&] { apply_rules(no_baffles, toml::parse("row_spacing = 0.1"), "t.toml"); })
                .find("rules.row_spacing = 0.1: expected a scene with at least 2 [[baffles]]"),
            std::string::npos);
  toml::table dams = toml::parse(dam_scene);
  EXPECT_NE(error_of([&] { apply_rules(dams, toml::parse("check_dam_spacing = { rule = \"van-dine\", n = 1.0 }"), "t.toml"); })
                .find("rules.check_dam_spacing.n = 1.0"),
            std::string::npos);
  EXPECT_NE(error_of([&] { apply_rules(dams, toml::parse("check_dam_spacing = { rule = \"dine\", n = 0.5 }"), "t.toml"); })
                .find("rules.check_dam_spacing.rule = \"dine\""),
            std::string::npos);
}

TEST(StudyDesign, ExpansionCounts) {
  const toml::table base = toml::parse(flume_scene);
  EXPECT_EQ(expand(design("[sweep]\n\"baffles.height\" = [0.08, 0.12, 0.16]\n\"material.friction_angle\" = [26, 28]\n"), base).size(), 6u);
  EXPECT_EQ(expand(design("[zip]\n\"baffles.height\" = [0.08, 0.12, 0.16]\n\"resolution.dx\" = [0.02, 0.01, 0.005]\n"), base).size(), 3u);
  const auto both = expand(design("[sweep]\n\"material.friction_angle\" = [26, 27, 28, 29]\n"
                                  "[zip]\n\"baffles.height\" = [0.08, 0.12]\n\"resolution.dx\" = [0.02, 0.01]\n"), base);
  ASSERT_EQ(both.size(), 8u);
  // zip pairs stay paired
  for (const auto& c : both) {
    const double h = *as_number(c.scene.at_path("baffles[0].height").node());
    const double dx = *as_number(c.scene.at_path("resolution.dx").node());
    EXPECT_EQ(h == 0.08, dx == 0.02);
  }
  EXPECT_EQ(expand(design(""), base).size(), 1u);
}

TEST(StudyDesign, EveryRowOrOneRow) {
  const toml::table base = toml::parse(flume_scene);
  const auto all = expand(design("[sweep]\n\"baffles.height\" = [0.2]\n"), base);
  for (int i = 0; i < 3; ++i)
    EXPECT_DOUBLE_EQ(*as_number(all[0].scene.get("baffles")->as_array()->get(i)->as_table()->get("height")), 0.2);
  const auto one = expand(design("[sweep]\n\"baffles[1].height\" = [0.2]\n"), base);
  EXPECT_DOUBLE_EQ(*as_number(one[0].scene.at_path("baffles[0].height").node()), 0.12);
  EXPECT_DOUBLE_EQ(*as_number(one[0].scene.at_path("baffles[1].height").node()), 0.2);
}

TEST(StudyDesign, RuleAsASweepAxis) {
  const auto cases = expand(design("[sweep]\n\"rules.row_spacing\" = [0.1, 0.3]\n"), toml::parse(flume_scene));
  ASSERT_EQ(cases.size(), 2u);
  EXPECT_NEAR(distance(cases[0].scene, "baffles", 2), 1.0, 1e-12);
  EXPECT_NEAR(distance(cases[1].scene, "baffles", 2), 1.4, 1e-12);
  const auto dams = expand(design("[rules]\ncheck_dam_spacing = { rule = \"van-dine\", n = 0.75 }\n"
                                  "[sweep]\n\"rules.check_dam_spacing.n\" = [0.5, 0.75]\n"), toml::parse(dam_scene));
  ASSERT_EQ(dams.size(), 2u);
  EXPECT_NEAR(distance(dams[0].scene, "check_dams", 1) - 0.8, 0.492, 0.0005);
  EXPECT_NEAR(distance(dams[1].scene, "check_dams", 1) - 0.8, 0.984, 0.0005);
}

TEST(StudyDesign, BadDesignsNameTheKey) {
  const toml::table base = toml::parse(flume_scene);
  const auto bad = [&](const std::string& body) {
    return error_of([&] { expand(design(body), base); });
  };
  EXPECT_NE(bad("[sweeps]\n").find("t.toml: sweeps = {}: expected one of the keys study"), std::string::npos);
  EXPECT_NE(bad("[run]\nrank = 2\n").find("run.rank = 2: expected one of the keys ranks"), std::string::npos);
  EXPECT_NE(bad("[sweep]\n\"material.friction_angle\" = []\n").find("sweep.\"material.friction_angle\" = []: expected a non-empty"), std::string::npos);
  EXPECT_NE(bad("[zip]\n\"baffles.height\" = [0.1, 0.2]\n\"resolution.dx\" = [0.01]\n").find("zip.\"resolution.dx\" = [0.01]: expected 2 values"),
            std::string::npos);
  EXPECT_NE(bad("[sweep]\n\"material.frction_angle\" = [26]\n").find("sweep.\"material.frction_angle\" = [26]: expected a key of the scene"),
            std::string::npos);
  EXPECT_NE(bad("[sweep]\n\"check_dams.height\" = [0.1]\n").find("sweep.\"check_dams.height\""), std::string::npos);
  EXPECT_NE(bad("[set]\n\"flume.slop\" = 20\n").find("set.\"flume.slop\" = 20: expected a key of the scene"), std::string::npos);
  EXPECT_NE(bad("[rules]\ncheck_dam_spacing = { rule = \"van-dine\", n = 0.75 }\n")
                .find("rules.check_dam_spacing = {n = 0.75, rule = \"van-dine\"}: expected a scene with at least 2 [[check_dams]]"),
            std::string::npos);
  EXPECT_NE(bad("[rules]\nspacing = 1\n").find("rules.spacing = 1: expected one of the keys row_spacing"), std::string::npos);
  EXPECT_NE(bad("[eq34]\nalpha = [2.5, 0.5]\n").find("eq34.alpha = [2.5, 0.5]"), std::string::npos);
  EXPECT_NE(bad("[sweep]\n\"rules.row_spacing.x\" = [1]\n").find("expected a rule given in [rules]"), std::string::npos);
  EXPECT_NE(error_of([] { parse_design("[study]\nname = \"Bad Name\"\nscene = \"s.toml\"\n", "t.toml", "."); }).find("study.name = \"Bad Name\""),
            std::string::npos);
  EXPECT_NE(error_of([] { parse_design("[study]\nname = \"x\"\n", "t.toml", "."); }).find("study.scene = (missing)"), std::string::npos);
  EXPECT_EQ(bad("[sweep]\n\"material.friction_angle\" = [26]\n"), "");  // and a good one passes
}

TEST(StudyCaseId, IndependentOfKeyOrderAndSensitiveToValues) {
  const toml::table a = toml::parse("[material]\ndensity = 1680.0\nfriction_angle = 27.5\n[run]\nend_time = 1.0\n[[blocks]]\nmin = [0.0, 0.0]\n");
  const toml::table b = toml::parse("[run]\nend_time = 1.0\n[material]\nfriction_angle = 27.5\ndensity = 1680.0\n[[blocks]]\nmin = [0.0, 0.0]\n");
  EXPECT_EQ(canonical_toml(a), canonical_toml(b));
  EXPECT_EQ(case_id(canonical_toml(a)), case_id(canonical_toml(b)));
  EXPECT_EQ(case_id(canonical_toml(a)).size(), 12u);
  for (const char* change : {"material.density", "material.friction_angle", "run.end_time"}) {
    toml::table c = a;
    set_key(c, change, toml::value<double>(*as_number(a.at_path(change).node()) * (1 + 1e-12)));
    EXPECT_NE(case_id(canonical_toml(c)), case_id(canonical_toml(a))) << change;
  }
  toml::table d = a;
  set_key(d, "blocks.min", toml::array{0.0, 1e-9});
  EXPECT_NE(case_id(canonical_toml(d)), case_id(canonical_toml(a)));
  // canonical text reads back to the same table
  EXPECT_EQ(canonical_toml(toml::parse(canonical_toml(a))), canonical_toml(a));
}

TEST(StudyCaseId, EngineDefaultsAreApplied) {
  // A scene that leaves a key at its default and one that writes the default have one id.
  const std::string base = "[tank]\nlength = 1.0\nheight = 0.2\n[[blocks]]\nmin = [0.0, 0.0]\nmax = [0.2, 0.1]\n";
  const auto id = [](const std::string& s) { return case_id(canonical_toml(resolve_with_engine(s, "s.toml"))); };
  EXPECT_EQ(id(base), id(base + "[material]\nfriction_angle = 27.5\n"));
  EXPECT_NE(id(base), id(base + "[material]\nfriction_angle = 28.0\n"));
  EXPECT_NE(error_of([] { resolve_with_engine("[material]\nfriction_angle = 95.0\n", "s.toml"); }).find("material.friction_angle"),
            std::string::npos);
}

TEST(StudyDesign, CompanionHasNoStructuresAndAGaugeAtTheFirstRow) {
  std::string gauge;
  const toml::table s = toml::parse(flume_scene);
  const auto c = companion_scene(s, gauge);
  ASSERT_TRUE(c);
  EXPECT_FALSE(c->get("baffles"));
  EXPECT_EQ(gauge, "eq34");
  const toml::array& g = *c->get("gauges")->as_array();
  ASSERT_EQ(g.size(), 2u);
  EXPECT_DOUBLE_EQ(*as_number(g.get(1)->as_table()->get("distance")), 0.8);
  EXPECT_DOUBLE_EQ(*structure_width(s), 0.02);
  EXPECT_DOUBLE_EQ(*structure_width(toml::parse(dam_scene)), 0.2);  // a dam spans the flume
  EXPECT_FALSE(companion_scene(*c, gauge));
}

TEST(StudyReport, CriticalHeight) {
  // run-out falls 30%, 20%, then 2% and 1%: critical at the third height.
  EXPECT_EQ(critical_index({0.08, 0.12, 0.16, 0.20, 0.25}, {1.0, 0.7, 0.56, 0.55, 0.545}, 0.05), std::optional<std::size_t>(2));
  EXPECT_EQ(critical_index({0.08, 0.12, 0.16}, {1.0, 0.7, 0.5}, 0.05), std::nullopt);  // still falling
  EXPECT_EQ(critical_index({0.08, 0.12, 0.16}, {1.0, 1.0, 1.0}, 0.05), std::optional<std::size_t>(0));
  // the tolerance is relative to the run-out, not metres
  EXPECT_EQ(critical_index({0.08, 0.12, 0.16, 0.20, 0.25}, {10.0, 7.0, 5.6, 5.5, 5.45}, 0.05), std::optional<std::size_t>(2));
  // a late fall restarts the search
  EXPECT_EQ(critical_index({1, 2, 3, 4}, {1.0, 0.99, 0.5, 0.49}, 0.05), std::optional<std::size_t>(2));
  // against the run-out without baffles (0.727 m): a run-out that tends to zero stops falling once a step
  // buys less than 5% of 0.727 m (36 mm); against itself its last step falls by 50%
  const std::vector<double> hs{0.08, 0.12, 0.16, 0.20, 0.25};
  EXPECT_EQ(critical_index(hs, {0.498, 0.340, 0.212, 0.060, 0.030}, 0.05, 0.727), std::optional<std::size_t>(3));
  EXPECT_EQ(critical_index(hs, {0.498, 0.340, 0.212, 0.060, 0.030}, 0.05), std::nullopt);
  EXPECT_EQ(critical_index(hs, {0.498, 0.340, 0.212, 0.060, 0.019}, 0.05, 0.727), std::nullopt);  // 41 mm: 5.6%
  // the bound is tol * ref: a fall of 4.9% of ref does not count, 5.1% does
  EXPECT_EQ(critical_index({1, 2}, {1.0, 1.0 - 0.049}, 0.05, 1.0), std::optional<std::size_t>(0));
  EXPECT_EQ(critical_index({1, 2}, {1.0, 1.0 - 0.051}, 0.05, 1.0), std::nullopt);
  EXPECT_EQ(critical_index({1, 2}, {0.5, 0.5 - 0.049}, 0.05, 1.0), std::optional<std::size_t>(0));  // 9.8% of itself
  // no reference (NaN or not positive): the fall is measured against the metric's own value
  EXPECT_EQ(critical_index({1, 2}, {0.5, 0.5 - 0.049}, 0.05, 0.0), std::nullopt);
  EXPECT_EQ(critical_index({1, 2}, {0.5, 0.5 - 0.049}, 0.05, NAN), std::nullopt);
}

// Over replicas: a fall counts only where the two heights' ranges do not overlap.
TEST(StudyReport, CriticalHeightCountsOnlyFallsBeyondTheSpread) {
  const std::vector<double> xs{0.08, 0.12, 0.16, 0.20}, ys{1.0, 0.7, 0.6, 0.59};
  // narrow ranges: the rule of one run (critical at the third height)
  auto k = critical_height(xs, ys, {0.99, 0.69, 0.59, 0.58}, {1.01, 0.71, 0.61, 0.60}, 0.05);
  EXPECT_EQ(k.index, std::optional<std::size_t>(2));
  EXPECT_FALSE(k.swamped);
  // the 14% fall from 0.12 to 0.16 m lies within the spread (0.7 in [0.55, 0.8], 0.6 in [0.45, 0.75])
  k = critical_height(xs, ys, {0.99, 0.55, 0.45, 0.58}, {1.01, 0.8, 0.75, 0.60}, 0.05);
  EXPECT_FALSE(k.index);
  EXPECT_TRUE(k.swamped);
  EXPECT_EQ(k.step, 1u);
  // a fall within the spread below a resolved one does not matter: the search stops at the first fall from the top
  k = critical_height(xs, ys, {0.5, 0.65, 0.59, 0.58}, {1.2, 0.75, 0.61, 0.60}, 0.05);
  EXPECT_EQ(k.index, std::optional<std::size_t>(2));
  EXPECT_FALSE(k.swamped);
  k = critical_height(xs, {1.0, 0.7, 0.69, 0.685}, {0.9, 0.69, 0.68, 0.68}, {1.2, 0.71, 0.70, 0.69}, 0.05);
  EXPECT_EQ(k.index, std::optional<std::size_t>(1));
}

// The paper's critical height: the tallest overtopped height (d >= H) and the next, and H*
// where d(H) = H, linear in d - H between them; or every height overtopped, or none.
TEST(StudyReport, OvertoppingFindsTheHeightThePileUpJustReaches) {
  const std::vector<double> xs{0.08, 0.12, 0.16, 0.20, 0.25};
  // overtopped up to 0.16 m (0.18 >= 0.16), not at 0.20 m (0.195 < 0.20): d - H = 0.02, -0.005
  auto o = overtopping(xs, {0.12, 0.16, 0.18, 0.195, 0.207});
  EXPECT_EQ(o.kind, Overtopping::bracketed);
  EXPECT_EQ(o.below, 2u);
  EXPECT_NEAR(o.height, 0.16 + 0.04 * 0.02 / 0.025, 1e-15);  // 0.192 m
  // d = H counts as overtopped: the crossing is that height itself
  o = overtopping(xs, {0.12, 0.16, 0.16, 0.195, 0.207});
  EXPECT_EQ(o.kind, Overtopping::bracketed);
  EXPECT_EQ(o.below, 2u);
  EXPECT_NEAR(o.height, 0.16, 1e-15);
  // the tallest overtopped height rules, below it a case may hold its pile-up
  o = overtopping(xs, {0.07, 0.13, 0.15, 0.21, 0.2});
  EXPECT_EQ(o.kind, Overtopping::bracketed);
  EXPECT_EQ(o.below, 3u);
  EXPECT_NEAR(o.height, 0.20 + 0.05 * 0.01 / 0.06, 1e-15);
  o = overtopping(xs, {0.12, 0.16, 0.18, 0.195, 0.26});
  EXPECT_EQ(o.kind, Overtopping::all_overtopped);
  EXPECT_EQ(o.below, 4u);
  EXPECT_EQ(overtopping(xs, {0.07, 0.1, 0.15, 0.19, 0.2}).kind, Overtopping::none_overtopped);
  // a missing depth (a case without the gauge's value) is not overtopped
  EXPECT_EQ(overtopping({0.1, 0.2}, {NAN, 0.15}).kind, Overtopping::none_overtopped);
}

// H*/h and its range: H* of the depths' minima over h's maximum, H* of their maxima over h's
// minimum; no range where either does not bracket H*, no ratio where the mean does not.
TEST(StudyReport, CriticalRatioTakesItsRangeFromTheDepthsAndTheApproachDepth) {
  const std::vector<double> xs{0.16, 0.20, 0.25}, mean{0.182, 0.206, 0.207}, lo{0.178, 0.198, 0.205},
      hi{0.186, 0.212, 0.209};
  const auto o = overtopping(xs, mean);
  ASSERT_EQ(o.kind, Overtopping::bracketed);
  const auto r = critical_ratio(xs, o, lo, hi, 0.0872, 0.0870, 0.0875);
  EXPECT_DOUBLE_EQ(r.ratio, o.height / 0.0872);
  // the minima cross between 0.16 and 0.20 (0.198 < 0.20), the maxima between 0.20 and 0.25
  const double star_lo = 0.16 + 0.04 * 0.018 / (0.018 + 0.002), star_hi = 0.20 + 0.05 * 0.012 / (0.012 + 0.041);
  EXPECT_NEAR(r.lo, star_lo / 0.0875, 1e-12);
  EXPECT_NEAR(r.hi, star_hi / 0.0870, 1e-12);
  EXPECT_LT(r.lo, r.ratio);
  EXPECT_GT(r.hi, r.ratio);
  // the maxima overtop the tallest: no range
  const auto open = critical_ratio(xs, o, lo, {0.186, 0.212, 0.26}, 0.0872, 0.0870, 0.0875);
  EXPECT_DOUBLE_EQ(open.ratio, r.ratio);
  EXPECT_TRUE(std::isnan(open.lo));
  EXPECT_TRUE(std::isnan(critical_ratio(xs, overtopping(xs, {0.1, 0.1, 0.1}), lo, hi, 0.0872, 0.087, 0.0875).ratio));
}

// [replicas] in a design: count and jitter, checked; a design that also sets the jitter's keys is refused.
TEST(StudyDesign, Replicas) {
  EXPECT_EQ(design("").replicas, 1);
  EXPECT_EQ(design("[replicas]\ncount = 4\n").replicas, 4);
  EXPECT_DOUBLE_EQ(design("[replicas]\ncount = 4\n").replica_jitter, 1e-3);
  EXPECT_DOUBLE_EQ(design("[replicas]\njitter = 0.01\n").replica_jitter, 0.01);
  EXPECT_NE(error_of([] { design("[replicas]\ncount = 0\n"); }).find("replicas.count = 0"), std::string::npos);
  EXPECT_NE(error_of([] { design("[replicas]\njitter = 0.5\n"); }).find("replicas.jitter = 0.5"), std::string::npos);
  EXPECT_NE(error_of([] { design("[replicas]\ncounts = 2\n"); }).find("counts"), std::string::npos);
  EXPECT_NE(error_of([] { design("[set]\n\"resolution.seed\" = 3\n[replicas]\ncount = 2\n"); }).find("resolution.seed = 3"),
            std::string::npos);
}

TEST(StudyReport, RichardsonRecoversAnExactPowerLaw) {
  const auto f = [](double h) { return 2.0 + 3.0 * h * h; };
  const auto r = richardson(0.01, f(0.01), 0.02, f(0.02), 0.04, f(0.04));
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->order, 2.0, 1e-9);
  EXPECT_NEAR(r->extrapolated, 2.0, 1e-9);
  EXPECT_NEAR(r->gci_fine, 1.25 * std::abs((f(0.01) - f(0.02)) / f(0.01)) / 3.0, 1e-12);
  EXPECT_FALSE(r->oscillatory);
  // unequal ratios (Celik's iteration) and first order
  const auto g = [](double h) { return 1.0 - 0.5 * h; };
  const auto q = richardson(0.01, g(0.01), 0.015, g(0.015), 0.03, g(0.03));
  ASSERT_TRUE(q);
  EXPECT_NEAR(q->order, 1.0, 1e-6);
  EXPECT_NEAR(q->extrapolated, 1.0, 1e-8);
  EXPECT_FALSE(richardson(0.01, 1.0, 0.02, 1.0, 0.04, 1.0));  // no differences, no order
}

TEST(StudyReport, ASeriesAtAFixedTimeIsLinearBetweenItsSamples) {
  const std::vector<double> t{0.0, 0.01, 0.02, 0.03}, f{1.0, 1.5, 3.5, -1e300};
  EXPECT_DOUBLE_EQ(*series_at(t, f, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(*series_at(t, f, 0.005), 1.25);
  EXPECT_DOUBLE_EQ(*series_at(t, f, 0.0175), 1.5 + 2.0 * 0.75);
  EXPECT_FALSE(series_at(t, f, 0.025));   // the next sample has no front
  EXPECT_FALSE(series_at(t, f, 0.04));    // past the last sample
  EXPECT_FALSE(series_at(t, f, -0.01));   // before the first
}

TEST(StudyReport, TheAsymptoticRangeNeedsOneSignAndAnOrderTheSchemeCanReach) {
  const auto at = [](auto f) { return *richardson(0.01, f(0.01), 0.02, f(0.02), 0.04, f(0.04)); };
  EXPECT_EQ(asymptotic_range(at([](double h) { return 2.0 + 3.0 * h * h; })), "yes");  // p = 2
  EXPECT_EQ(asymptotic_range(at([](double h) { return 2.0 + 3.0 * h; })), "yes");      // p = 1
  EXPECT_EQ(asymptotic_range(at([](double h) { return 2.0 + 3.0 * std::pow(h, 0.55); })), "yes");
  EXPECT_EQ(asymptotic_range(at([](double h) { return 2.0 + 3.0 * std::pow(h, 2.45); })), "yes");
  EXPECT_EQ(asymptotic_range(at([](double h) { return 2.0 + 3.0 * h * h * h; })), "no: p > 2.5");
  EXPECT_EQ(asymptotic_range(at([](double h) { return 2.0 + 3.0 * std::pow(h, 0.4); })), "no: p < 0.5");
  // differences of alternating sign: 1.0, 1.2, 1.1
  EXPECT_EQ(asymptotic_range(*richardson(0.01, 1.0, 0.02, 1.2, 0.04, 1.1)), "no: oscillating");
}

namespace {

// A series.h5 as sph writes it (the engine's own writer): time, a structure's force and its
// pressure lattice, 2 points across x 3 heights, with their (x, y, z).
std::string write_lattice_series(const std::string& name, const std::vector<double>& area = {}) {
  const std::string path = testing::TempDir() + name;
  sph::io::SeriesWriter w(path);
  const double times[] = {0.0, 0.01, 0.02, 0.03};
  const double force[] = {0.0, 2.0, 5.0, 5.0};  // the first of two equal peaks counts
  for (int k = 0; k < 4; ++k) {
    w.append("time", times[k]);
    w.append("structures/row1.b1/force", force[k]);
    w.append("structures/row1/force", 10 * force[k]);  // a row: no lattice of its own
    // points ordered height-major as the engine writes them; pressure = 1000 k + 100 z_index + y_index
    std::vector<double> row;
    for (int z = 0; z < 3; ++z)
      for (int y = 0; y < 2; ++y) row.push_back(1000.0 * k + 100.0 * z + y);
    w.append_row("structures/row1.b1/pressure", row);
  }
  std::vector<double> xyz;
  for (int z = 0; z < 3; ++z)
    for (int y = 0; y < 2; ++y) xyz.insert(xyz.end(), {0.8, 0.01 + 0.02 * y, 0.02 * z + 0.01});
  w.set_attribute("structures/row1.b1/pressure", "points_xyz_m", xyz);
  if (!area.empty()) w.set_attribute("structures/row1.b1/pressure", "point_area_m2", area);
  return path;
}

}  // namespace

TEST(StudyReport, PressureProfileAtThePeakForceSample) {
  const std::string file = write_lattice_series("profile.h5");
  EXPECT_EQ(profiled_structure(file), "row1.b1");
  const auto p = pressure_profile(file, "row1.b1");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->sample, 2u);
  EXPECT_DOUBLE_EQ(p->time, 0.02);
  EXPECT_DOUBLE_EQ(p->force, 5.0);
  ASSERT_EQ(p->height.size(), 3u);
  for (int z = 0; z < 3; ++z) {
    EXPECT_NEAR(p->height[z], 0.02 * z + 0.01, 1e-15);
    EXPECT_DOUBLE_EQ(p->pressure[z], 2000.0 + 100.0 * z + 0.5);  // the mean across the face
  }
  EXPECT_FALSE(pressure_profile(file, "row1"));      // no lattice
  EXPECT_FALSE(pressure_profile(file, "row2.b1"));   // no such structure
  EXPECT_FALSE(pressure_profile(testing::TempDir() + "missing.h5", "row1.b1"));
  // its peak, as the convergence table carries it: the top level at the peak force's sample
  const auto m = profile_peak_metrics(file);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_DOUBLE_EQ(m.at("structure.row1.b1.profile_peak_pressure_pa"), 2200.5);
  EXPECT_NEAR(m.at("structure.row1.b1.profile_peak_height_m"), 0.05, 1e-15);
  EXPECT_TRUE(profile_peak_metrics(testing::TempDir() + "missing.h5").empty());
}

// A half baffle's lattice: the point on the mirror (y index 1) stands for half a cell, and
// the mean across the face weighs it so.
TEST(StudyReport, PressureProfileWeighsThePointsByTheirArea) {
  const std::string file = write_lattice_series("profile-area.h5", {2e-4, 1e-4, 2e-4, 1e-4, 2e-4, 1e-4});
  const auto p = pressure_profile(file, "row1.b1");
  ASSERT_TRUE(p);
  for (int z = 0; z < 3; ++z) EXPECT_NEAR(p->pressure[z], 2000.0 + 100.0 * z + 1.0 / 3, 1e-9);
}

TEST(StudyReport, ProfiledStructureIsRowOneOrTheFirstDam) {
  const std::string file = testing::TempDir() + "dams.h5";
  {
    sph::io::SeriesWriter w(file);
    w.append("time", 0.0);
    for (const char* s : {"dam2", "dam1"}) {
      w.append(std::string("structures/") + s + "/force", 1.0);
      w.append_row(std::string("structures/") + s + "/pressure", std::vector<double>{1.0, 2.0});
    }
  }
  EXPECT_EQ(profiled_structure(file), "dam1");
  EXPECT_EQ(profiled_structure(testing::TempDir() + "missing.h5"), "");
}

TEST(StudyDesign, SeveralScenesMakeASceneAxis) {
  const Design d = parse_design("[study]\nname = \"p\"\nscene = [\"a.toml\", \"b.toml\"]\n"
                                "[sweep]\n\"material.friction_angle\" = [26.0, 28.0]\n",
                                "p.toml", "designs");
  ASSERT_EQ(d.scene_paths.size(), 2u);
  EXPECT_EQ(d.scene_paths[1], std::filesystem::path("designs/b.toml"));
  EXPECT_EQ(d.scene_path, d.scene_paths[0]);
  EXPECT_EQ(d.axis_keys(), (std::vector<std::string>{"scene", "material.friction_angle"}));
  // one scene: no scene axis
  EXPECT_EQ(design("[sweep]\n\"material.friction_angle\" = [26.0]\n").axis_keys(),
            std::vector<std::string>{"material.friction_angle"});
  for (const char* bad : {"[]", "[\"a.toml\", \"a.toml\"]", "[\"a.toml\", 3]", "3", "[\"\"]"}) {
    const std::string msg = error_of([&] {
      parse_design(std::string("[study]\nname = \"p\"\nscene = ") + bad + "\n", "p.toml", ".");
    });
    EXPECT_NE(msg.find(std::string("p.toml: study.scene = ") + bad + ": expected a scene file path"), std::string::npos)
        << bad << ": " << msg;
  }
}

TEST(StudyRules, Eq34ComparesOneStructureNotARowTotal) {
  EXPECT_TRUE(is_row_total("row1"));
  EXPECT_TRUE(is_row_total("row12"));
  EXPECT_FALSE(is_row_total("row1.b2"));
  EXPECT_FALSE(is_row_total("dam1"));
  EXPECT_FALSE(is_row_total("row"));
  const std::map<std::string, double> baffles{{"structure.row1.peak_force_n", 12.1}, {"structure.row1.b1.peak_force_n", 4.0},
                                              {"structure.row1.b2.peak_force_n", 4.2}, {"structure.row2.peak_force_n", 7.0},
                                              {"structure.row2.b1.peak_force_n", 3.1}, {"structure.row1.b2.peak_pressure_pa", 9e3},
                                              {"runout_m", 0.3}};
  EXPECT_DOUBLE_EQ(*single_structure_peak_force(baffles), 4.2);
  EXPECT_DOUBLE_EQ(*single_structure_peak_force({{"structure.dam1.peak_force_n", 80.0}, {"structure.dam2.peak_force_n", 20.0}}), 80.0);
  EXPECT_FALSE(single_structure_peak_force({{"structure.row1.peak_force_n", 12.1}, {"front_position_m", 1.0}}));
}

// sph's stop on a signal (end_reason "terminated" after SIGTERM, "interrupted" after SIGINT or
// SIGHUP; exit 4 or 130, or exit 0 through a launcher that loses the code) is a failed case,
// never a done one.
TEST(StudyOutcome, TerminatedRunIsFailed) {
  const auto dir = std::filesystem::temp_directory_path() / ("study-outcome-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (const std::string why : {"terminated", "interrupted"}) {
    std::ofstream(dir / "summary.toml") << "steps = 90\nend_reason = \"" << why << "\"\nmessage = \"stopped\"\n";
    for (const int code : {4, 130, 1, 0}) {
      const RunOutcome o = read_outcome(dir, code, 1.0, false);
      EXPECT_EQ(o.status, "failed") << why << " " << code;
      EXPECT_EQ(o.end_reason, why) << code;
    }
  }
  std::ofstream(dir / "summary.toml") << "steps = 90\nend_reason = \"end_time\"\n";
  EXPECT_EQ(read_outcome(dir, 0, 1.0, false).status, "done");
  std::filesystem::remove_all(dir);
}

// The floor unfolded: a point on the slope keeps (x, z); one on the run-out floor a past the
// toe and n above it is at L + a along the floor and n above it.
TEST(StudyPictures, FloorUnfoldsTheRunoutRegion) {
  const double slope = 26.0 * M_PI / 180.0, L = 1.5;
  const Floor f{L, slope};
  const auto on_slope = f.unfold(0.7, 0.03);
  EXPECT_DOUBLE_EQ(on_slope[0], 0.7);
  EXPECT_DOUBLE_EQ(on_slope[1], 0.03);
  const double a = 0.4, n = 0.05, c = std::cos(slope), s = std::sin(slope);
  const auto past = f.unfold(L + a * c - n * s, a * s + n * c);
  EXPECT_NEAR(past[0], L + a, 1e-12);
  EXPECT_NEAR(past[1], n, 1e-12);
  const auto tank = Floor{}.unfold(3.0, 0.2);  // a tank: no toe
  EXPECT_EQ(tank[0], 3.0);
  EXPECT_EQ(tank[1], 0.2);
}

namespace {

// A layer of particles on a lattice of spacing d: x in [x0, x0 + nx d), y in [0, ny d),
// z in [0, nz d), each of density rho.
ParticleSnapshot layer(double x0, double d, int nx, int ny, int nz, double rho) {
  ParticleSnapshot p;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) {
        p.pos.insert(p.pos.end(), {x0 + (i + 0.5) * d, (j + 0.5) * d, (k + 0.5) * d});
        p.vel.insert(p.vel.end(), {0.0, 0.0, 0.0});
        p.rho.push_back(rho);
      }
  return p;
}

}  // namespace

// A uniform layer 4 particles deep of spacing 5 mm, each of mass rho0 d^3: 20 mm thick where
// it lies, nothing elsewhere; compressed to 2 rho0, half as thick (the volume is m / rho).
TEST(StudyPictures, DepositIsTheParticleVolumesOverTheCellArea) {
  const double d = 0.005, rho0 = 1680.0, m = rho0 * d * d * d;
  const ParticleSnapshot p = layer(0.2, d, 8, 12, 4, rho0);  // x in [0.2, 0.24), y in [0, 0.06)
  const Deposit dep = deposit(p, Floor{1.0, 0.4}, m, 2 * d, 0.1, 0.3, false, 0.06, 1);
  ASSERT_EQ(dep.nx, 20u);
  ASSERT_EQ(dep.ny, 6u);
  for (std::size_t iy = 0; iy < dep.ny; ++iy)
    for (std::size_t ix = 0; ix < dep.nx; ++ix) {
      const bool in = ix >= 10 && ix < 14;
      EXPECT_NEAR(dep.at(ix, iy), in ? 4 * d : 0.0, 1e-12) << ix << " " << iy;
    }
  EXPECT_NEAR(dep.volume(), 8 * 12 * 4 * d * d * d, 1e-15);
  const Deposit dense = deposit(layer(0.2, d, 8, 12, 4, 2 * rho0), Floor{1.0, 0.4}, m, 2 * d, 0.1, 0.3, false, 0.06, 1);
  EXPECT_NEAR(dense.at(11, 2), 2 * d, 1e-12);
  // plane strain: mass per unit width rho0 d^2, one row, the same thickness
  ParticleSnapshot flat = layer(0.2, d, 8, 1, 4, rho0);
  for (std::size_t i = 0; i < flat.size(); ++i) flat.pos[3 * i + 1] = 0.0;
  const Deposit profile = deposit(flat, Floor{}, rho0 * d * d, 2 * d, 0.1, 0.3, true, 0.0, 1);
  ASSERT_EQ(profile.ny, 1u);
  EXPECT_NEAR(profile.at(12, 0), 4 * d, 1e-12);
  EXPECT_NEAR(profile.at(9, 0), 0.0, 1e-15);
}

// A strip of 1/3 of a 0.3 m width with material 20 mm deep in its lower half only, y in [0, 0.05):
// reflected about y = 0.1 and 0.2 it lies in [0, 0.05), (0.15, 0.25] and nowhere else.
TEST(StudyPictures, AMirrorStripIsReflectedToTheFullWidth) {
  const double d = 0.01, m = 1000.0 * d * d * d;
  const ParticleSnapshot p = layer(0.0, d, 5, 5, 2, 1000.0);  // x in [0, 0.05): one cell along
  const Deposit dep = deposit(p, Floor{}, m, 0.05, 0.0, 0.05, false, 0.3, 3);
  ASSERT_EQ(dep.ny, 6u);
  const double expected[] = {2 * d, 0, 0, 2 * d, 2 * d, 0};
  for (std::size_t iy = 0; iy < 6; ++iy) EXPECT_NEAR(dep.at(0, iy), expected[iy], 1e-12) << iy;
  EXPECT_NEAR(dep.volume(), 3 * 5 * 5 * 2 * d * d * d, 1e-15);  // three copies of the strip
}

// particles.h5 as the engine's own writer makes it, read back: the snapshots in time order,
// the nearest one to a time, and its fields.
TEST(StudyPictures, SnapshotsReadBackFromTheEnginesFile) {
  const std::string dir = testing::TempDir() + "snapshots";
  std::filesystem::remove_all(dir);
  {
    sph::io::SnapshotWriter w(dir);
    for (int k = 0; k < 3; ++k) {
      const std::vector<double> x{0.1 * k, 0.0, 0.02, 0.3, 0.05, 0.01}, v{1.0 + k, 0, 0, 0, 2, 0}, rho{1680, 1700};
      const std::vector<double> p{0, 0}, g{0, 0};
      const std::vector<std::int64_t> id{0, 1};
      w.write(0.05 * k, 100 * k, {x, v, rho, p, g, id});
    }
  }
  const std::string file = dir + "/particles.h5";
  const auto list = list_snapshots(file);
  ASSERT_EQ(list.size(), 3u);
  EXPECT_EQ(list[2].group, "step_000000200");
  EXPECT_DOUBLE_EQ(list[1].time, 0.05);
  EXPECT_EQ(nearest_snapshot(list, 0.08)->group, "step_000000200");
  EXPECT_EQ(nearest_snapshot(list, 0.07)->group, "step_000000100");
  EXPECT_FALSE(nearest_snapshot({}, 0.1));
  const auto s = read_snapshot(file, list[1].group);
  ASSERT_TRUE(s);
  ASSERT_EQ(s->size(), 2u);
  EXPECT_DOUBLE_EQ(s->pos[0], 0.1);
  EXPECT_DOUBLE_EQ(s->pos[5], 0.01);
  EXPECT_DOUBLE_EQ(s->vel[0], 2.0);
  EXPECT_DOUBLE_EQ(s->rho[1], 1700.0);
  EXPECT_FALSE(read_snapshot(file, "step_000000300"));
  EXPECT_TRUE(list_snapshots(testing::TempDir() + "missing.h5").empty());
}

// Row 1's peak load from series.h5: the row's total, else the first dam; none without load.
TEST(StudyPictures, Row1PeakIsTheRowsLargestLoad) {
  const auto peak = row1_peak(write_lattice_series("peak.h5"));
  ASSERT_TRUE(peak);
  EXPECT_EQ(peak->structure, "row1");
  EXPECT_DOUBLE_EQ(peak->time, 0.02);
  EXPECT_DOUBLE_EQ(peak->force, 50.0);
  const std::string file = testing::TempDir() + "unloaded.h5";
  {
    sph::io::SeriesWriter w(file);
    for (const double t : {0.0, 0.01}) {
      w.append("time", t);
      w.append("structures/dam1/force", 0.0);
    }
  }
  EXPECT_FALSE(row1_peak(file));
}

// The unit of a design axis from the scene schema, as the report's axis labels print it.
TEST(StudyPictures, KeyUnitsComeFromTheSceneSchema) {
  EXPECT_EQ(sph::key_unit("baffles.height"), "m");
  EXPECT_EQ(sph::key_unit("baffles[1].distance"), "m");
  EXPECT_EQ(sph::key_unit("material.friction_angle"), "deg");
  EXPECT_EQ(sph::key_unit("material.density"), "kg/m3");
  EXPECT_EQ(sph::key_unit("run.end_time"), "s");
  EXPECT_EQ(sph::key_unit("resolution.h_factor"), "");  // dimensionless
  EXPECT_EQ(sph::key_unit("material.nothing"), "");
  EXPECT_EQ(sph::key_unit("scene"), "");
}
