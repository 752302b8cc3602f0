// The field registry (Particles::for_each_field): a field added to it is reordered with the
// material and survives a checkpoint round trip, as every field of Particles does.
#include <gtest/gtest.h>

#include <filesystem>
#include <numeric>

#include "io/output.hpp"
#include "sim/checkpoint.hpp"
#include "tagged_particles.hpp"

namespace {

using namespace sph;
using sph::testing::tag_of;
using sph::testing::TaggedParticles;

// n material particles with ids 10, 11, ... and nw walls; every field a function of the id
// (walls: of their index), so that a lost or crossed row shows.
TaggedParticles<2> tagged(std::size_t n, std::size_t nw) {
  TaggedParticles<2> P;
  P.n_material = n;
  P.n_wall = nw;
  P.id.resize(n);
  std::iota(P.id.begin(), P.id.end(), 10);
  P.resize_all(n + nw);
  P.resize_material_state();
  P.tag.resize(n);
  for (std::size_t j = 0; j < n + nw; ++j) {
    const double s = j < n ? double(P.id[j]) : -double(j);
    P.x[j] = Vec<2>(s, 2 * s);
    P.mass[j] = 1.0 + s;
  }
  P.assign_keys();
  for (std::size_t i = 0; i < n; ++i) {
    const double s = double(P.id[i]);
    P.x_n[i] = Vec<2>(s, -s);
    P.rho_n[i] = 1000.0 + s;
    P.surface_normal[i] = Vec<2>(0.0, s);
    P.shift[i] = Vec<2>(s, 0.0);
    P.tag[i] = tag_of(P.id[i]);
  }
  return P;
}

TEST(FieldRegistry, AFieldAddedToTheListIsReorderedWithTheMaterial) {
  TaggedParticles<2> P = tagged(6, 2);
  const std::vector<std::uint32_t> order{4, 0, 5, 2};  // drops 1 and 3
  reorder_fields(P, order, order.size());
  ASSERT_EQ(P.n_material, 4u);
  ASSERT_EQ(P.tag.size(), 4u);
  ASSERT_EQ(P.surface_normal.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(P.id[i], 10 + std::int64_t(order[i]));
    EXPECT_EQ(P.tag[i], tag_of(P.id[i])) << i;
    EXPECT_EQ(P.surface_normal[i][1], double(P.id[i])) << i;
    EXPECT_EQ(P.x_n[i][0], double(P.id[i])) << i;
    EXPECT_EQ(P.key[i] >> 16, std::uint64_t(P.id[i])) << i;
  }
  // The walls follow the material in the evaluation fields, in their order.
  ASSERT_EQ(P.x.size(), 6u);
  EXPECT_EQ(P.x[4][0], -6.0);
  EXPECT_EQ(P.x[5][0], -7.0);
}

TEST(FieldRegistry, AFieldAddedToTheListSurvivesACheckpointRoundTrip) {
  const TaggedParticles<2> P = tagged(5, 3);
  io::Checkpoint c = checkpoint_rows(P, [&](std::size_t i) { return Vec<2>(P.x_n[i][0], 7.0); });
  // Named datasets: the saved fields, the build positions, and the new field.
  std::vector<std::string> names;
  for (const auto& f : c.fields) names.push_back(f.name);
  EXPECT_EQ(names, (std::vector<std::string>{"p", "mass", "sigma", "grad_rho", "calm", "grad_v", "kernel_sum",
                                             "surface_normal", "strain_rate", "x_n", "v_n", "rho_n", "dv", "drho",
                                             "unwrap", "tag", "x_build"}));
  c.scene = "[run]\n";
  c.state["solver.step"] = {3};
  const auto dir = std::filesystem::temp_directory_path() / ("sph-fields-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string file = (dir / "checkpoint.h5").string();
  io::write_checkpoint_rows(file, c, 0, c.id.size());
  io::write_checkpoint_state(file, c);
  const io::Checkpoint r = io::read_checkpoint(file);
  std::filesystem::remove_all(dir);

  // A scene of 2 material particles (other ids) and the same 3 walls takes the checkpoint's 5.
  TaggedParticles<2> Q = tagged(2, 3);
  Q.id = {0, 1};
  load_material(Q, r);
  ASSERT_EQ(Q.n_material, 5u);
  ASSERT_EQ(Q.tag.size(), 5u);
  ASSERT_EQ(Q.x.size(), 8u);
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(Q.id[i], P.id[i]);
    EXPECT_EQ(Q.tag[i], tag_of(P.id[i])) << i;
    EXPECT_EQ(Q.x_n[i], P.x_n[i]) << i;
    EXPECT_EQ(Q.rho_n[i], P.rho_n[i]) << i;
    EXPECT_EQ(Q.mass[i], P.mass[i]) << i;
    EXPECT_EQ(Q.x[i], Vec<2>(P.x_n[i][0], 7.0)) << i;   // the build position
    EXPECT_EQ(Q.rho[i], P.rho_n[i]) << i;
    EXPECT_EQ(Q.surface_normal[i], P.surface_normal[i]) << i;  // kept by a sleeping particle: saved
    EXPECT_EQ(Q.shift[i], Vec<2>::Zero()) << i;                // derived: not saved
    EXPECT_EQ(Q.key[i] >> 16, std::uint64_t(P.id[i])) << i;
  }
  // The walls are the scene's (Q's walls sat at rows 2-4, with mass 1 - row).
  for (std::size_t w = 0; w < 3; ++w) EXPECT_EQ(Q.mass[5 + w], 1.0 - double(2 + w)) << w;
}

}  // namespace
