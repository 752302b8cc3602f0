// Dam break (water, Newtonian, 2D) against Koshizuka & Oka (1996).
#include <gtest/gtest.h>

#include <cmath>

#include "scenes.hpp"
#include "sim/simulation.hpp"

TEST(DamBreak, FrontFollowsKoshizukaOka) {
  const double a = 0.146, g = 9.81;
  const double t_scale = std::sqrt(2.0 * g / a);  // T = t sqrt(2g/a)
  const sph::Scene s = sph::testing::dam_break(a, a / 40.0, 3.2 / t_scale);
  const sph::RunResult r = sph::run_scene(s, {});
  ASSERT_EQ(r.exit_code, 0) << r.message;
  const double data[3][2] = {{0.769, 1.252}, {1.935, 2.241}, {3.096, 3.624}};
  for (const auto& d : data) {
    const double t = d[0] / t_scale;
    // Linear interpolation of the sampled front.
    const auto& T = r.series.time;
    std::size_t k = 1;
    while (k + 1 < T.size() && T[k] < t) ++k;
    const double w = (t - T[k - 1]) / (T[k] - T[k - 1]);
    const double front = (1 - w) * r.series.front_position[k - 1] + w * r.series.front_position[k];
    const double Z = front / a;
    EXPECT_NEAR(Z, d[1], 0.10 * d[1]) << "T = " << d[0];
    std::printf("T = %.3f  Z = %.3f  (Koshizuka-Oka %.3f)\n", d[0], Z, d[1]);
  }
}
