// The flume scenes: static loads on a check dam, and the shipped scenes run at a coarse dx.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <variant>

#include <fmt/format.h>

#include "scene/scene.hpp"
#include "sim/simulation.hpp"

namespace {

using namespace sph;

// A horizontal flume (slope 0) with a layer of depth H held at rest between the container's
// back wall and a check dam taller than H at the gate.
std::string static_layer(double H, double dx, int dimension, double phi) {
  const double Lc = 0.3, W = 0.06;
  return fmt::format(R"(
[run]
dimension = {}
end_time = 0.6
output_interval = 0.01
[resolution]
dx = {}
[material]
friction_angle = {}
[flume]
slope = 0.0
length = 1.0
width = {}
runout_length = 0.2
[container]
length = {}
volume = {}
height = 0.3
[[check_dams]]
distance = 0.0
height = {}
thickness = 0.04
)",
                     dimension, dx, phi, W, Lc, W * Lc * H, 2 * H, H);
}

// The hydrostatic thrust 1/2 rho g H^2 w on the dam, from the pressure lattice and from the
// momentum exchange with the dam's virtual particles, after the layer has settled. The
// exchange carries the deviatoric stress too, which Eq. 20 leaves undetermined at rest
// (tan(phi) p in the direction of whatever strain rate is left): `boundary_tol` states it.
void expect_hydrostatic_thrust(int dimension, double dx, double phi, double boundary_tol) {
  const double H = 0.06, W = 0.06;
  const Scene s = parse_scene(static_layer(H, dx, dimension, phi), {}, "static.toml");
  const RunResult r = run_scene(s, RunOptions{});
  ASSERT_EQ(r.exit_code, 0) << r.message;
  const double expected = 0.5 * 1680.0 * 9.81 * H * H * W;
  const auto& f = r.series.named.at("structures/dam1/force");
  const auto& fb = r.series.named.at("structures/dam1/force_boundary");
  // The mean over the last 0.2 s (the layer at rest).
  const std::size_t n = f.size(), k0 = n - 20;
  double mf = 0, mfb = 0;
  for (std::size_t k = k0; k < n; ++k) mf += f[k] / (n - k0), mfb += fb[k] / (n - k0);
  EXPECT_NEAR(mf, expected, 0.05 * expected) << "pressure lattice";
  EXPECT_NEAR(mfb, expected, boundary_tol * expected) << "boundary momentum exchange";
  EXPECT_LT(r.number("max_wall_penetration_m"), 0.25 * dx);
}

// Frictionless (tau = 0): both measures see the pressure alone.
TEST(FlumeStatic, FrictionlessLayerPushesTheDamWithTheHydrostaticThrust) {
  expect_hydrostatic_thrust(2, 0.005, 0.0, 0.05);
}

// The paper's sand: the lattice (pressure) still reads the thrust within 5%; the exchange
// differs by the deviatoric stress at rest (measured +15% at dx = 5 mm, -6% at 2.5 mm).
TEST(FlumeStatic, SandLayerPushesTheDamWithTheHydrostaticThrust) {
  expect_hydrostatic_thrust(2, 0.005, 27.5, 0.25);
}

}  // namespace

namespace {

std::string shipped(const std::string& name) {
  return std::string(SPH_SOURCE_DIR) + "/designs/scenes/" + name + ".toml";
}

RunResult run_shipped(const std::string& name, const std::vector<std::string>& set) {
  return run_scene(load_scene(shipped(name), set), RunOptions{});
}

// flume.toml in plane strain at dx = 10 mm, to rest: the paper's measurements (Sec. 3).
TEST(FlumeScene, FlowWithoutStructuresMatchesThePaperBands) {
  const RunResult r = run_shipped("flume", {"resolution.dx=0.01"});
  ASSERT_EQ(r.exit_code, 0) << r.message;
  EXPECT_EQ(r.end_reason, "at_rest");
  // Mass: what is left plus what left through the open end is what started.
  EXPECT_NEAR(r.number("mass_final_kg") + r.number("mass_removed_kg"), r.number("mass_initial_kg"),
              1e-9 * r.number("mass_initial_kg"));
  EXPECT_NEAR(r.number("mass_initial_kg"), 100.0, 1.0);
  // The front at the 0.8 m gauge: 3.1 m/s in the paper; its depth peaks near 0.08 m.
  EXPECT_GT(r.number("gauge.g1.front_velocity_mps"), 2.0);
  EXPECT_LT(r.number("gauge.g1.front_velocity_mps"), 4.5);
  EXPECT_GT(r.number("gauge.g1.max_depth_m"), 0.04);
  EXPECT_LT(r.number("gauge.g1.max_depth_m"), 0.12);
  // About half of E_P(0) dissipated in the paper (held: 0.3-0.7). Measured 0.47, at rest at
  // 4.7 s (paper: 5.5 s; docs/validation/flume.md). Without the floor's shear continued across
  // it (WallStressPass) the thin tail creeps down the 26 deg slope: 0.75, at rest at 10.2 s.
  const double ratio = r.number("energy.dissipated_final_j") / r.number("energy.potential_initial_j");
  EXPECT_GT(ratio, 0.3);
  EXPECT_LT(ratio, 0.7);
  EXPECT_LT(r.number("time_to_rest_s"), 8.0);
  EXPECT_GT(r.number("runout_m"), 0.0);
  EXPECT_EQ(r.number("max_wall_penetration_m"), 0.0);
}

// Hard case, thin structures: the quick demo's baffles are 0.02 m thick and wide, 2 particles
// at dx = 10 mm, and the deposit piles up behind row 1. Without the contact of structures
// (numerics.structure_contact = false) a particle got dx/2 into a row-1 baffle at t = 1.137 s
// and the watchdog stopped the run (exit 3, measured); with it the run goes on, and nothing gets
// more than a tenth of dx into any structure (measured: 0.05 mm at 1.3 s).
TEST(HardCases, ThinBafflesHoldTheDepositPilingUpBehindThem) {
  const RunResult r = run_shipped("flume-baffles-quick", {"run.end_time=1.2", "run.stop_at_rest=false"});
  ASSERT_EQ(r.exit_code, 0) << r.message;
  EXPECT_EQ(r.end_reason, "end_time");
  EXPECT_LT(r.number("max_wall_penetration_m"), 0.1 * 0.01);
  EXPECT_NEAR(r.number("mass_final_kg") + r.number("mass_removed_kg"), r.number("mass_initial_kg"),
              1e-9 * r.number("mass_initial_kg"));
  EXPECT_GT(r.number("structure.row1.peak_force_boundary_n"), 0.0);
  EXPECT_GT(r.number("structure.row1.peak_force_n"), 0.0);
  // The paper's measure, 10 points up the middle of the face, against the whole face's lattice:
  // on a whole baffle (row1.b2) and on one the strip's mirror cuts in half (row2.b2, whose
  // middle is the mirror), each point standing for the piece's own width. Measured to 1.2 s:
  // 1.17 and 0.89 (1.17 and 1.12 with Eq. 21 on the side walls, which threw particles back
  // into the flow before row 2): one column of 10 points swings with how the flow spreads
  // across the face, by +-20% here. Counting a half baffle's points for the whole width
  // would read 2x (or 0.5x).
  for (const char* b : {"row1.b2", "row2.b2"}) {
    const double centre = r.number(fmt::format("structure.{}.centre_line_force_n", b));
    const double face = r.number(fmt::format("structure.{}.lattice_peak_force_n", b));
    std::printf("%s: centre line %.4g N, whole face %.4g N (%.3f)\n", b, centre, face, centre / face);
    EXPECT_GT(centre, 0.75 * face) << b;
    EXPECT_LT(centre, 1.33 * face) << b;
  }
}

// A smaller release (0.01 m3, a 2 m flume) so that the 3D strip runs in minutes: the baffle
// array, the same flume without structures, and the two check dams, to t = 1.5 s. Within
// 1.5 s this release puts only a particle or two past 1.3 m with either structure (measured),
// so the flow plane p2 moves to 0.86 m: past the first baffle row, on top of the first dam.
const std::vector<std::string> kSmall = {"container.volume=0.01", "container.length=0.4",
                                         "flume.length=2.0", "run.end_time=1.5",
                                         "run.stop_at_rest=false", "resolution.dx=0.01",
                                         "flow_planes[1].distance=0.86"};

TEST(FlumeScene, BafflesTakeTheLoadRowByRowAndHoldTheFlowBack) {
  const RunResult baffles = run_shipped("flume-baffles", kSmall);
  ASSERT_EQ(baffles.exit_code, 0) << baffles.message;
  const RunResult open = run_shipped("flume", kSmall);
  ASSERT_EQ(open.exit_code, 0) << open.message;
  const RunResult dams = run_shipped("flume-check-dams", kSmall);
  ASSERT_EQ(dams.exit_code, 0) << dams.message;
  EXPECT_LT(baffles.number("model.width_fraction"), 1.0);  // the mirror strip
  // The first row carries the largest peak force.
  const double f1 = baffles.number("structure.row1.peak_force_n");
  EXPECT_GT(f1, baffles.number("structure.row2.peak_force_n"));
  EXPECT_GT(f1, baffles.number("structure.row3.peak_force_n"));
  EXPECT_GT(baffles.number("structure.row1.peak_force_boundary_n"), 0.0);
  // No particle passes through (or into) a baffle: the watchdog stops a run at dx/2.
  EXPECT_LT(baffles.number("max_wall_penetration_m"), 0.5 * 0.01);
  // The baffles hold the front back; the dams stop more of the flow than the baffles do.
  EXPECT_LT(baffles.number("front_position_m"), open.number("front_position_m") - 0.1);
  EXPECT_LT(dams.number("flow_plane.p2.volume_m3"), 0.5 * baffles.number("flow_plane.p2.volume_m3"));
  EXPECT_LT(baffles.number("flow_plane.p2.volume_m3"), open.number("flow_plane.p2.volume_m3"));
}

}  // namespace

// A summary value of another type than a number (model.kind, model.cropped).
template <class T>
T summary_value(const RunResult& r, const std::string& key) {
  for (const auto& e : r.summary)
    if (e.key == key) return std::get<T>(e.value);
  throw std::out_of_range("summary has no key " + key);
}

// A shipped scene run as `set` says, and again with `extra` on top: the model and the reduced
// one (or the reverse), each of which must finish.
struct RunPair {
  RunResult first, second;
};
RunPair run_pair(const std::string& name, const std::vector<std::string>& set,
                 const std::vector<std::string>& extra) {
  std::vector<std::string> both = set;
  both.insert(both.end(), extra.begin(), extra.end());
  RunPair r{run_shipped(name, set), run_shipped(name, both)};
  EXPECT_EQ(r.first.exit_code, 0) << r.first.message;
  EXPECT_EQ(r.second.exit_code, 0) << r.second.message;
  return r;
}

// Cropping (docs/validation/model-reduction.md): flume.toml in plane strain at dx = 20 mm to t = 2 s, with its
// run-out measured (the whole 7 m) and without (run.measure_runout = false: cut 0.5 m past the
// last flow plane, at 2.0 m). Upstream of the crop the two measure the same flow; past it the
// cropped run removes what arrives, counts its mass and energy, and reports no front.
TEST(Cropping, ACroppedFlumeMeasuresWhatTheWholeFlumeDoes) {
  const auto [whole, cut] = run_pair("flume", {"resolution.dx=0.02", "run.end_time=2.0"}, {"run.measure_runout=false"});
  ASSERT_FALSE(HasFailure());
  EXPECT_EQ(summary_value<std::string>(whole, "model.kind"), "2d");
  EXPECT_FALSE(summary_value<bool>(whole, "model.cropped"));
  EXPECT_TRUE(summary_value<bool>(cut, "model.cropped"));
  EXPECT_NEAR(cut.number("model.domain_end_m"), 2.0, 1e-12);
  EXPECT_DOUBLE_EQ(whole.number("model.domain_end_m"), 7.0);
  EXPECT_LT(cut.number("boundary_particles"), 0.5 * whole.number("boundary_particles"));
  // The flow passed the crop: a fifth of the mass left through it.
  EXPECT_GT(cut.number("mass_removed_kg"), 0.1 * cut.number("mass_initial_kg"));
  EXPECT_EQ(whole.number("particles_removed"), 0);
  EXPECT_NEAR(cut.number("mass_final_kg") + cut.number("mass_removed_kg"), cut.number("mass_initial_kg"),
              1e-12 * cut.number("mass_initial_kg"));
  // No front and no run-out where the flow ran off the domain.
  EXPECT_FALSE(cut.has("runout_m"));
  EXPECT_FALSE(cut.has("front_position_m"));
  EXPECT_TRUE(whole.has("runout_m"));
  // What it measures upstream, against the whole flume. The two runs differ from the first
  // step at the rounding level (other virtual particles, in another order; every removal
  // re-sorts the material) and the flow's chaos grows that. Measured with the crop 0.14, 0.28,
  // 0.42, 0.5 and 0.56 m past p2: p2 +3.1, +1.3, +0.4, +2.2, +0.9% (not monotonic: one particle
  // of this slice is 0.44% of p2's volume), p1 within 0.3%, the gauge depth within 0.2% (a
  // hundredth of a spacing). The tail's drain towards the crop is resolved at 10 mm (docs/validation/model-reduction.md).
  for (const char* key : {"gauge.g1.max_depth_m", "gauge.g1.front_velocity_mps", "gauge.g1.arrival_time_s"})
    EXPECT_NEAR(cut.number(key), whole.number(key), 0.01 * whole.number(key)) << key;
  for (const char* key : {"flow_plane.p1.volume_m3", "flow_plane.p2.volume_m3", "flow_plane.p1.peak_m3ps",
                          "flow_plane.p2.peak_m3ps"})
    EXPECT_NEAR(cut.number(key), whole.number(key), 0.03 * whole.number(key)) << key;
  // Energy: what left carried its share out, and the books close; E_D counts only the
  // dissipation inside the domain, so it is less than the whole flume's.
  const double e0 = cut.number("energy.potential_initial_j");
  EXPECT_GT(cut.number("energy.removed_j"), 0.1 * e0);
  EXPECT_NEAR(cut.number("energy.kinetic_final_j") + cut.number("energy.potential_final_j") +
                  cut.number("energy.dissipated_final_j") + cut.number("energy.removed_j"),
              e0, 1e-9 * e0);
  EXPECT_GT(cut.number("energy.dissipated_final_j"), 0.0);
  EXPECT_LT(cut.number("energy.dissipated_final_j"), whole.number("energy.dissipated_final_j"));
  std::printf("cropped at %.3f m: %.0f of %.0f boundary particles, wall %.2f s against %.2f s\n",
              cut.number("model.domain_end_m"), cut.number("boundary_particles"),
              whole.number("boundary_particles"), cut.number("wall_time_s"), whole.number("wall_time_s"));
}

// A structure's load at a sample is its mean over the output interval before it, measured
// every run.load_interval (here 1 ms, at two consecutive steps) and at the sample: the mean of
// the loads that a run sampled every 1 ms with the same measurements reads, to rounding (the
// same steps; what is measured does not change the state), and its design loads are that
// run's. With load_interval = 0 a sample is the load at its step alone, and the design loads
// follow from the series by hand. The peaks are the series' maxima. The check-dam scene in
// plane strain at 20 mm, through the impact on the first dam.
TEST(FlumeLoads, ASampleIsTheMeanLoadOverItsInterval) {
  const std::vector<std::string> base{"resolution.dx=0.02", "run.end_time=0.6", "run.stop_at_rest=false",
                                      "run.load_window=0.01"};
  auto with = [&](std::vector<std::string> extra) {
    extra.insert(extra.begin(), base.begin(), base.end());
    return run_shipped("flume-check-dams", extra);
  };
  const RunResult mean = with({"run.output_interval=0.01", "run.load_interval=0.001"});
  const RunResult fine = with({"run.output_interval=0.001", "run.load_interval=0.001"});
  const RunResult alone = with({"run.output_interval=0.001", "run.load_interval=0"});
  for (const RunResult* r : {&mean, &fine, &alone}) ASSERT_EQ(r->exit_code, 0) << r->message;
  ASSERT_EQ(fine.series.time.size(), 10 * (mean.series.time.size() - 1) + 1);
  for (const char* kind : {"force", "force_boundary"}) {
    const auto& m = mean.series.named.at(fmt::format("structures/dam1/{}", kind));
    const auto& f = fine.series.named.at(fmt::format("structures/dam1/{}", kind));
    EXPECT_DOUBLE_EQ(m[0], f[0]);  // t = 0: the load then
    double largest = 0.0, spike = 0.0;
    for (std::size_t j = 1; j < m.size(); ++j) {
      double sum = 0.0;
      for (std::size_t k = 10 * (j - 1) + 1; k <= 10 * j; ++k) sum += f[k];
      EXPECT_NEAR(m[j], sum / 10, 1e-12 * std::max(1.0, std::abs(sum))) << kind << " sample " << j;
      largest = std::max(largest, m[j]);
    }
    for (const double v : f) spike = std::max(spike, v);
    const std::string key = fmt::format("structure.dam1.{}", kind == std::string("force") ? "lattice_peak_force_n" : "peak_force_boundary_n");
    EXPECT_DOUBLE_EQ(mean.number(key), largest) << key;
    EXPECT_DOUBLE_EQ(fine.number(key), spike) << key;
    // In plane strain the centre line is the lattice's one column.
    if (kind == std::string("force"))
      EXPECT_NEAR(mean.number("structure.dam1.centre_line_force_n"), largest, 1e-12 * largest);
    std::printf("dam 1 %s: peak of the 10 ms means %.4g N, of the 1 ms means %.4g N\n", kind, largest, spike);
  }
  // The mean run measured the same steps as the fine one: its design loads are the fine run's.
  for (const char* key : {"impact_force_n", "impact_time_s", "impulse_ns", "static_force_n"})
    EXPECT_NEAR(mean.number(fmt::format("structure.dam1.{}", key)), fine.number(fmt::format("structure.dam1.{}", key)),
                1e-9 * std::abs(fine.number(fmt::format("structure.dam1.{}", key))))
        << key;
  // The design loads of the run without a load interval from its exchange series, by hand: its
  // samples are its measurements. The impact load is the largest trailing mean over the window
  // (10 ms: 10 samples), the impulse the trapezoids' sum, the static load the mean of the last
  // rest_hold (0.2 s: 200 samples).
  const auto& f = alone.series.named.at("structures/dam1/force_boundary");
  const auto& t = alone.series.time;
  double impact = 0.0, impulse = 0.0, held = 0.0;
  for (std::size_t k = 0; k < f.size(); ++k) {
    double w = 0.0;
    const std::size_t n = std::min<std::size_t>(10, k + 1);
    for (std::size_t j = k + 1 - n; j <= k; ++j) w += f[j] / n;
    impact = std::max(impact, w);
    if (k) impulse += 0.5 * (f[k] + f[k - 1]) * (t[k] - t[k - 1]);
    if (k + 200 >= f.size()) held += f[k] / 200;
  }
  EXPECT_NEAR(alone.number("structure.dam1.impact_force_n"), impact, 1e-9 * impact);
  EXPECT_NEAR(alone.number("structure.dam1.impulse_ns"), impulse, 1e-9 * impulse);
  EXPECT_NEAR(alone.number("structure.dam1.static_force_n"), held, 1e-9 * std::abs(held) + 1e-12);
  EXPECT_DOUBLE_EQ(alone.number("structure.dam1.peak_force_n"), std::max(impact, held));
}

// The reported impact load is a property of the flow, not of the sampling: the check-dam
// scene in plane strain at 20 mm through the impact on dam 1 (and its row), sampled every 10 ms and
// every 2 ms with the same loads every 1 ms and the default window, reads the same impact load,
// impulse and time within 2% (the peak of the 10 ms means moves by much more).
TEST(FlumeLoads, TheImpactLoadDoesNotMoveWithTheOutputInterval) {
  const std::vector<std::string> base{"resolution.dx=0.02", "run.end_time=0.8", "run.stop_at_rest=false",
                                      "run.load_interval=0.001"};
  auto with = [&](const char* interval) {
    std::vector<std::string> set = base;
    set.push_back(interval);
    return run_shipped("flume-check-dams", set);
  };
  const RunResult coarse = with("run.output_interval=0.01"), fine = with("run.output_interval=0.002");
  ASSERT_EQ(coarse.exit_code, 0) << coarse.message;
  ASSERT_EQ(fine.exit_code, 0) << fine.message;
  for (const char* key : {"impact_force_n", "impulse_ns", "impact_time_s"}) {  // dam 1: the flow reaches dam 2 after 0.8 s
    const std::string k = fmt::format("structure.dam1.{}", key);
    std::printf("%-34s 10 ms %-10.5g 2 ms %-10.5g\n", k.c_str(), coarse.number(k), fine.number(k));
    EXPECT_GT(coarse.number(k), 0.0) << k;
    EXPECT_NEAR(coarse.number(k), fine.number(k), 0.02 * fine.number(k)) << k;
  }
  std::printf("the peak of the sample means: 10 ms %.5g N, 2 ms %.5g N\n",
              coarse.number("structure.dam1.peak_force_boundary_n"), fine.number("structure.dam1.peak_force_boundary_n"));
}

// Nor with the load interval: measured every 6 steps (1.2 ms at 20 mm), the leap-frog's
// odd-even mode was caught in one phase and the impulse read 4.1% above the every-step one
// (37.63 against 36.13 N s; 5 or 7 steps: 36.13, 36.09). Each measurement is now made at two
// consecutive steps.
TEST(FlumeLoads, TheLoadsDoNotMoveWithTheParityOfTheLoadInterval) {
  auto with = [&](const char* interval) {
    return run_shipped("flume-check-dams", {"resolution.dx=0.02", "run.end_time=0.8", "run.stop_at_rest=false",
                                            "run.output_interval=0.01", interval});
  };
  const RunResult even = with("run.load_interval=0.0012"), every = with("run.load_interval=0.0002");
  ASSERT_EQ(even.exit_code, 0) << even.message;
  ASSERT_EQ(every.exit_code, 0) << every.message;
  for (const char* key : {"impact_force_n", "impulse_ns"}) {
    const std::string k = fmt::format("structure.dam1.{}", key);
    std::printf("%-30s every 6 steps %-10.5g every step %-10.5g\n", k.c_str(), even.number(k), every.number(k));
    EXPECT_GT(every.number(k), 0.0) << k;
    EXPECT_NEAR(even.number(k), every.number(k), 0.01 * every.number(k)) << k;
  }
}

namespace {
// |a/b - 1|, printed with its name, for the reduction tables below.
double rel(const char* what, double reduced, double full) {
  const double d = reduced / full - 1.0;
  std::printf("  %-34s reduced %-11.5g full %-11.5g %+6.1f%%\n", what, reduced, full, 100.0 * d);
  return std::abs(d);
}
// The time integral of a structure series (N s), over the samples of the run.
double impulse(const RunResult& r, const std::string& path) {
  const auto& f = r.series.named.at(path);
  const auto& t = r.series.time;
  double sum = 0.0;
  for (std::size_t k = 1; k < f.size(); ++k) sum += f[k] * (t[k] - t[k - 1]);
  return sum;
}
}  // namespace

// The run-out from the deposit is a property of the flow: flume.toml in plane strain at 20 mm,
// to rest, with c and c (1 +- 3e-5), which turns rounding into a few percent of chaos. The
// volume quantile (runout_m) must stay within +-5% of its mean; the front's run-out
// (runout_front_m), which a few outrunning grains move, is printed beside it. Measured
// (docs/validation/flume.md): runout_m 0.708, 0.693, 0.680 m (+-2.0%); runout_front_m 0.250,
// 0.446, 0.311 m (+-33%).
TEST(FlumeScene, TheRunOutFromTheDepositDoesNotMoveWithRounding) {
  std::vector<double> runout, front;
  for (const double c : {35.0, 35.0 * (1 + 3e-5), 35.0 * (1 - 3e-5)}) {
    const RunResult r = run_shipped("flume", {"resolution.dx=0.02", fmt::format("numerics.sound_speed={:.17g}", c)});
    ASSERT_EQ(r.exit_code, 0) << r.message;
    ASSERT_EQ(r.end_reason, "at_rest");
    runout.push_back(r.number("runout_m"));
    front.push_back(r.number("runout_front_m"));
    std::printf("c = %.6f m/s: runout_m %.4f, runout_front_m %.4f, runout_volume_m3 %.5f\n", c, runout.back(),
                front.back(), r.number("runout_volume_m3"));
  }
  // The spread as +- around the mean: the largest |x - mean| / mean.
  auto spread = [](const std::vector<double>& v) {
    const double mean = (v[0] + v[1] + v[2]) / 3.0;
    double d = 0.0;
    for (const double x : v) d = std::max(d, std::abs(x - mean));
    return d / mean;
  };
  std::printf("spread +- around the mean: runout_m %.1f%%, runout_front_m %.1f%%\n", 100 * spread(runout),
              100 * spread(front));
  EXPECT_GT(runout[0], 0.0);
  EXPECT_LT(spread(runout), 0.05);
}

// Model reduction, measured (docs/validation/model-reduction.md): flume.toml in plane strain against
// the 3D flume at the same dx = 20 mm, to t = 1 s. The 3D run is 4 particles wide (0.08 m, the
// release scaled with it): with free-slip walls and no structures the flow is uniform across
// the width, and between mirror walls a lattice 4 wide is the same discrete problem as one 10
// wide (0.2 m); the lists reach 3.76 dx, within the width (2 wide they do not: images of
// images are not made, and that run put the front 5.9% behind). Measured, plane strain
// against 3D: the front at 1 s -3.4% (+12.1% on a Zen 5: not held), the gauge depth +2.4%, the
// front velocity there -1.5%, the volume past 1.0 m -3.1%, E_K peak -2.1%, E_D -0.6%.
TEST(ModelReduction, PlaneStrainAgainstThreeDForTheFlume) {
  const auto [plane, full] = run_pair("flume", {"resolution.dx=0.02", "run.end_time=1.0"},
                                      {"run.model=full", "flume.width=0.08", "container.volume=0.0238"});
  ASSERT_FALSE(HasFailure());
  ASSERT_EQ(summary_value<std::string>(plane, "model.kind"), "2d");
  ASSERT_EQ(summary_value<std::string>(full, "model.kind"), "full");
  std::printf("plane strain against 3D, dx = 20 mm, t = 1 s:\n");
  // Extensive results are for the flume each run models: the 3D one is 0.08 of 0.2 m wide.
  const double w = 0.2 / 0.08;
  EXPECT_LT(rel("gauge depth", plane.number("gauge.g1.max_depth_m"), full.number("gauge.g1.max_depth_m")), 0.05);
  EXPECT_LT(rel("front velocity at the gauge", plane.number("gauge.g1.front_velocity_mps"),
                full.number("gauge.g1.front_velocity_mps")), 0.05);
  EXPECT_LT(rel("volume past 1.0 m", plane.number("flow_plane.p1.volume_m3"),
                w * full.number("flow_plane.p1.volume_m3")), 0.05);
  EXPECT_LT(rel("E_K peak", plane.number("energy.kinetic_peak_j"), w * full.number("energy.kinetic_peak_j")), 0.05);
  EXPECT_LT(rel("E_D", plane.number("energy.dissipated_final_j"), w * full.number("energy.dissipated_final_j")), 0.05);
  // Printed, not held: the front is the outermost continuum particle, a few grains. It read -3.4%
  // on a Zen 3 (AVX2) and +12.1% on a Zen 5 (AVX-512), whose pair loops round differently.
  rel("front at 1 s", plane.number("front_position_m"), full.number("front_position_m"));
  std::printf("  wall time: %.1f s against %.1f s (%.0f and %.0f particles)\n", plane.number("wall_time_s"),
              full.number("wall_time_s"), plane.number("particles"), full.number("particles"));
}

// The same for the mirror strip against the full width for the baffles: the
// quick scene's staggered rows (flume-baffles.toml's layout on the scaled-down flume) in the
// W/3 strip against the full width, to t = 0.6 s, at dx = W/21 = 9.52 mm so that the strip's
// edges are symmetry planes of the full width's lattice (7 spacings). Loads are 10 ms means
// (docs/user/outputs.md). Measured figures, and row 2's and each baffle's peaks (printed, not
// held: 2 particles per baffle width), are in docs/validation/model-reduction.md.
TEST(ModelReduction, MirrorStripAgainstTheFullWidthForTheBaffles) {
  const auto [strip, full] = run_pair(
      "flume-baffles-quick", {"resolution.dx=0.009523809523809525", "run.end_time=0.6", "run.stop_at_rest=false"},
      {"run.model=full"});
  ASSERT_FALSE(HasFailure());
  ASSERT_EQ(summary_value<std::string>(strip, "model.kind"), "strip");
  ASSERT_NEAR(strip.number("model.width_fraction"), 1.0 / 3, 1e-12);
  std::printf("W/3 strip against the full width, dx = 9.52 mm, t = 0.6 s:\n");
  // Printed, not held, as for the plane strain above: the front is the outermost continuum
  // particle, a few grains. It read +0.1% with Eq. 21 on the side walls, -9.7% with the wall
  // contact (25 Dec), while every other value here stayed within 3%.
  rel("front", strip.number("front_position_m"), full.number("front_position_m"));
  // The gauge 30 mm before row 1: the depth of the passing flow, the largest within 0.12 s of
  // the front's arrival (row 1's peak load comes at 0.46-0.47 s). Afterwards the pile-up
  // behind row 1 backs up to the gauge, a local heap whose top moves by +-10% at the rounding
  // level (docs/validation/model-reduction.md): printed, not held.
  const auto passing_depth = [](const RunResult& r) {
    const double t0 = r.number("gauge.g1.arrival_time_s");
    double top = 0.0;
    for (std::size_t k = 0; k < r.series.time.size(); ++k)
      if (r.series.time[k] <= t0 + 0.12) top = std::max(top, r.series.gauge_depth[0][k]);
    return top;
  };
  EXPECT_LT(rel("gauge depth, passing flow", passing_depth(strip), passing_depth(full)), 0.05);
  rel("gauge depth to 0.6 s (pile-up)", strip.number("gauge.g1.max_depth_m"), full.number("gauge.g1.max_depth_m"));
  EXPECT_LT(rel("E_K peak", strip.number("energy.kinetic_peak_j"), full.number("energy.kinetic_peak_j")), 0.05);
  EXPECT_LT(rel("E_D", strip.number("energy.dissipated_final_j"), full.number("energy.dissipated_final_j")), 0.05);
  EXPECT_LT(rel("volume past row 1", strip.number("flow_plane.p1.volume_m3"), full.number("flow_plane.p1.volume_m3")),
            0.05);
  EXPECT_LT(rel("row 1 peak force, exchange", strip.number("structure.row1.peak_force_boundary_n"),
                full.number("structure.row1.peak_force_boundary_n")), 0.05);
  EXPECT_LT(rel("row 1 peak force, lattice", strip.number("structure.row1.peak_force_n"),
                full.number("structure.row1.peak_force_n")), 0.05);
  for (const char* row : {"row1", "row2"})
    for (const char* kind : {"force", "force_boundary"}) {
      const std::string path = fmt::format("structures/{}/{}", row, kind);
      EXPECT_LT(rel((std::string(row) + " impulse, " + kind).c_str(), impulse(strip, path), impulse(full, path)), 0.10);
    }
  // The peak on one baffle, averaged over the row's baffles.
  auto mean_peak = [](const RunResult& r, const char* row, int n, const char* key) {
    double sum = 0.0;
    for (int b = 1; b <= n; ++b) {
      const double v = r.number(fmt::format("structure.{}.b{}.{}", row, b, key));
      std::printf("    %s.b%d %s %.5g\n", row, b, key, v);
      sum += v;
    }
    return sum / n;
  };
  for (const char* key : {"peak_force_n", "peak_force_boundary_n"})
    for (const auto& [row, n] : {std::pair{"row1", 3}, std::pair{"row2", 4}}) {
      std::printf("  strip:\n");
      const double reduced = mean_peak(strip, row, n, key);
      std::printf("  full:\n");
      const double whole = mean_peak(full, row, n, key);
      rel(fmt::format("{} baffle peak, {}", row, key).c_str(), reduced, whole);
    }
  rel("row 2 peak force, lattice", strip.number("structure.row2.peak_force_n"), full.number("structure.row2.peak_force_n"));
  rel("row 2 peak force, exchange", strip.number("structure.row2.peak_force_boundary_n"),
      full.number("structure.row2.peak_force_boundary_n"));
  std::printf("  wall time: %.1f s against %.1f s (%.0f and %.0f particles)\n", strip.number("wall_time_s"),
              full.number("wall_time_s"), strip.number("particles"), full.number("particles"));
}
