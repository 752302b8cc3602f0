// Unit tests of the scene layer: parsing, defaults, validation messages, --set overrides,
// to_toml round trips and load_scene (docs/user/scenes.md).
#include "scene/scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace sph {
// Failure output shows a scene as its TOML.
void PrintTo(const Scene& s, std::ostream* os) { *os << "\n" << to_toml(s); }
}  // namespace sph

namespace {

using sph::BlockConfig;
using sph::GaugeConfig;
using sph::InputError;
using sph::MaterialModel;
using sph::ModelChoice;
using sph::Scene;
using sph::WallKind;
using Vec3 = std::array<double, 3>;

constexpr const char* kSource = "test.toml";

// The smallest valid scene: a 2D tank and one block, everything else defaulted.
const std::string kMinimal = R"(
[tank]
length = 1.0
height = 0.5

[[blocks]]
min = [0.0, 0.0]
max = [0.2, 0.3]
)";

// kMinimal followed by more tables (TOML allows tables after an array-of-tables entry).
std::string with(const std::string& more) { return kMinimal + "\n" + more + "\n"; }

// A 2D or 3D scene with the given [tank] lines and [[blocks]] text.
std::string tank_scene(const std::string& tank_lines, const std::string& blocks, int dim = 2) {
  return "[run]\ndimension = " + std::to_string(dim) + "\n\n[tank]\n" + tank_lines + "\n\n" +
         blocks + "\n";
}

std::string block(const std::string& min, const std::string& max) {
  return "[[blocks]]\nmin = " + min + "\nmax = " + max + "\n";
}

// The default 3D tank: 1 x 0.1 x 1 (length, width, height).
std::string scene3d(const std::string& blocks) { return tank_scene("", blocks, 3); }

Scene parse(const std::string& text, const std::vector<std::string>& overrides = {}) {
  return sph::parse_scene(text, overrides, kSource);
}

// The InputError message, or "" (and a test failure) when nothing was thrown.
std::string error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    parse(text, overrides);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return "";
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// ------------------------------------------------------------------------------------------
// SceneParse: valid scenes and their values.

TEST(SceneParse, MinimalSceneTakesTheStructDefaults) {
  const Scene s = parse(kMinimal);
  EXPECT_EQ(s.run, sph::RunConfig{});
  EXPECT_EQ(s.resolution, sph::ResolutionConfig{});
  EXPECT_EQ(s.material, sph::MaterialConfig{});
  EXPECT_EQ(s.numerics, sph::NumericsConfig{});
  EXPECT_EQ(s.gravity, sph::GravityConfig{});
  sph::TankConfig tank;
  tank.length = 1.0;
  tank.height = 0.5;
  EXPECT_EQ(s.tank, tank);
  ASSERT_EQ(s.blocks.size(), 1u);
  EXPECT_EQ(s.blocks[0].min, (Vec3{0, 0, 0}));
  EXPECT_EQ(s.blocks[0].max, (Vec3{0.2, 0, 0.3}));
  EXPECT_EQ(s.blocks[0].velocity, (Vec3{0, 0, 0}));
  EXPECT_TRUE(s.gauges.empty());
  EXPECT_TRUE(s.name.empty());
}

TEST(SceneParse, StructDefaultsAreThoseOfTheHeader) {
  // Guards the documented defaults other code relies on.
  const Scene s = parse(kMinimal);
  EXPECT_EQ(s.run.dimension, 2);
  EXPECT_EQ(s.run.model, ModelChoice::automatic);
  EXPECT_EQ(s.resolution.dx, 0.01);
  EXPECT_EQ(s.resolution.h_factor, 1.75);
  EXPECT_EQ(s.material.model, MaterialModel::granular);
  EXPECT_EQ(s.material.friction_angle, 27.5);
  EXPECT_EQ(s.numerics.boundary_layers, 0);
  EXPECT_TRUE(s.numerics.structure_contact);
  EXPECT_TRUE(s.numerics.shifting);
  EXPECT_EQ(s.gravity.g, 9.81);
  EXPECT_EQ(s.tank.floor, WallKind::no_slip);
  EXPECT_EQ(s.tank.walls, WallKind::free_slip);
  EXPECT_EQ(s.tank.floor_friction_angle, 21.8);
}

const std::string kFull3D = R"(
[run]
dimension = 3
model = "full"
end_time = 2.5
output_interval = 0.005
snapshot_interval = 0.0
stop_at_rest = true
rest_fraction = 0.02
rest_hold = 0.5

[resolution]
dx = 0.005
h_factor = 1.3

[material]
model = "newtonian"
density = 1000.0
friction_angle = 0.0
cohesion = 12.5
viscosity = 0.001

[numerics]
sound_speed = 20.0
cfl = 0.1
artificial_viscosity = 0.0
density_diffusion = 0.0
shifting = false
shifting_threshold = 1.5
shifting_coefficient = 2.0
strain_rate_floor = 1e-6
boundary_layers = 4
structure_contact = false
density_bound = 0.25

[gravity]
g = 9.80665
angle = -31.0

[tank]
length = 2.0
width = 0.2
height = 0.8
floor = "coulomb"
floor_friction_angle = 25.0
walls = "open"
periodic_x = true

[[blocks]]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.2, 0.3]
velocity = [1.0, 0.0, -0.5]

[[blocks]]
min = [1.0, 0.05, 0.0]
max = [1.2, 0.15, 0.1]

[[gauges]]
name = "g1"
distance = 0.5

[[gauges]]
name = "toe-2"
distance = 2.0
)";

TEST(SceneParse, FullSceneReadsEveryKey) {
  const Scene s = parse(kFull3D);
  EXPECT_EQ(s.run.dimension, 3);
  EXPECT_EQ(s.run.model, ModelChoice::full);
  EXPECT_EQ(s.run.end_time, 2.5);
  EXPECT_EQ(s.run.output_interval, 0.005);
  EXPECT_EQ(s.run.snapshot_interval, 0.0);
  EXPECT_TRUE(s.run.stop_at_rest);
  EXPECT_EQ(s.run.rest_fraction, 0.02);
  EXPECT_EQ(s.run.rest_hold, 0.5);
  EXPECT_EQ(s.resolution.dx, 0.005);
  EXPECT_EQ(s.resolution.h_factor, 1.3);
  EXPECT_EQ(s.material.model, MaterialModel::newtonian);
  EXPECT_EQ(s.material.density, 1000.0);
  EXPECT_EQ(s.material.friction_angle, 0.0);
  EXPECT_EQ(s.material.cohesion, 12.5);
  EXPECT_EQ(s.material.viscosity, 0.001);
  EXPECT_EQ(s.numerics.sound_speed, 20.0);
  EXPECT_EQ(s.numerics.cfl, 0.1);
  EXPECT_EQ(s.numerics.artificial_viscosity, 0.0);
  EXPECT_EQ(s.numerics.density_diffusion, 0.0);
  EXPECT_FALSE(s.numerics.shifting);
  EXPECT_EQ(s.numerics.shifting_threshold, 1.5);
  EXPECT_EQ(s.numerics.shifting_coefficient, 2.0);
  EXPECT_EQ(s.numerics.strain_rate_floor, 1e-6);
  EXPECT_EQ(s.numerics.boundary_layers, 4);
  EXPECT_FALSE(s.numerics.structure_contact);
  EXPECT_EQ(s.numerics.density_bound, 0.25);
  EXPECT_EQ(s.gravity.g, 9.80665);
  EXPECT_EQ(s.gravity.angle, -31.0);
  EXPECT_EQ(s.tank.length, 2.0);
  EXPECT_EQ(s.tank.width, 0.2);
  EXPECT_EQ(s.tank.height, 0.8);
  EXPECT_EQ(s.tank.floor, WallKind::coulomb);
  EXPECT_EQ(s.tank.floor_friction_angle, 25.0);
  EXPECT_EQ(s.tank.walls, WallKind::open);
  EXPECT_TRUE(s.tank.periodic_x);
  ASSERT_EQ(s.blocks.size(), 2u);
  EXPECT_EQ(s.blocks[0].min, (Vec3{0, 0, 0}));
  EXPECT_EQ(s.blocks[0].max, (Vec3{0.4, 0.2, 0.3}));
  EXPECT_EQ(s.blocks[0].velocity, (Vec3{1.0, 0.0, -0.5}));
  EXPECT_EQ(s.blocks[1].min, (Vec3{1.0, 0.05, 0.0}));
  EXPECT_EQ(s.blocks[1].max, (Vec3{1.2, 0.15, 0.1}));
  EXPECT_EQ(s.blocks[1].velocity, (Vec3{0, 0, 0}));
  ASSERT_EQ(s.gauges.size(), 2u);
  EXPECT_EQ(s.gauges[0].name, "g1");
  EXPECT_EQ(s.gauges[0].distance, 0.5);
  EXPECT_EQ(s.gauges[1].name, "toe-2");
  EXPECT_EQ(s.gauges[1].distance, 2.0);
}

TEST(SceneParse, IntegersAreAcceptedWhereFloatsAreExpected) {
  const Scene s = parse(R"(
[material]
density = 2000
friction_angle = 30
[gravity]
g = 10
angle = -5
[tank]
length = 2
height = 1
[[blocks]]
min = [0, 0]
max = [1, 1]
velocity = [2, -1]
[[gauges]]
name = "a"
distance = 1
)");
  EXPECT_EQ(s.material.density, 2000.0);
  EXPECT_EQ(s.material.friction_angle, 30.0);
  EXPECT_EQ(s.gravity.g, 10.0);
  EXPECT_EQ(s.gravity.angle, -5.0);
  EXPECT_EQ(s.tank.length, 2.0);
  EXPECT_EQ(s.blocks[0].max, (Vec3{1, 0, 1}));
  EXPECT_EQ(s.blocks[0].velocity, (Vec3{2, 0, -1}));
  EXPECT_EQ(s.gauges[0].distance, 1.0);
}

TEST(SceneParse, TwoDAcceptsXZPairsAndXYZTriples) {
  const Scene pair = parse(tank_scene("", block("[0.1, 0.2]", "[0.3, 0.4]")));
  EXPECT_EQ(pair.blocks[0].min, (Vec3{0.1, 0.0, 0.2}));
  EXPECT_EQ(pair.blocks[0].max, (Vec3{0.3, 0.0, 0.4}));
  // In 2D the y of a triple is kept but not used: no volume, inside or overlap check on it.
  const Scene triple =
      parse(tank_scene("width = 0.1", block("[0.1, 5.0, 0.2]", "[0.3, -5.0, 0.4]")));
  EXPECT_EQ(triple.blocks[0].min, (Vec3{0.1, 5.0, 0.2}));
  EXPECT_EQ(triple.blocks[0].max, (Vec3{0.3, -5.0, 0.4}));
}

TEST(SceneParse, TankWidthIsOnlyCheckedIn3D) {
  EXPECT_EQ(parse(tank_scene("width = 0.0", block("[0, 0]", "[0.2, 0.2]"))).tank.width, 0.0);
  EXPECT_EQ(parse(tank_scene("width = -1.0", block("[0, 0]", "[0.2, 0.2]"))).tank.width, -1.0);
}

TEST(SceneParse, EveryEnumSpellingMaps) {
  const std::pair<const char*, ModelChoice> models[] = {{"auto", ModelChoice::automatic},
                                                        {"full", ModelChoice::full}};
  for (const auto& [text, value] : models)
    EXPECT_EQ(parse(with(std::string("[run]\nmodel = \"") + text + "\"")).run.model, value) << text;
  const std::pair<const char*, MaterialModel> materials[] = {
      {"granular", MaterialModel::granular}, {"newtonian", MaterialModel::newtonian}};
  for (const auto& [text, value] : materials)
    EXPECT_EQ(parse(with(std::string("[material]\nmodel = \"") + text + "\"")).material.model,
              value)
        << text;
  const std::pair<const char*, WallKind> floors[] = {{"no-slip", WallKind::no_slip},
                                                     {"free-slip", WallKind::free_slip},
                                                     {"coulomb", WallKind::coulomb}};
  for (const auto& [text, value] : floors)
    EXPECT_EQ(parse(tank_scene(std::string("floor = \"") + text + "\"", block("[0,0]", "[0.2,0.2]")))
                  .tank.floor,
              value)
        << text;
  const std::pair<const char*, WallKind> walls[] = {{"no-slip", WallKind::no_slip},
                                                    {"free-slip", WallKind::free_slip},
                                                    {"open", WallKind::open}};
  for (const auto& [text, value] : walls)
    EXPECT_EQ(parse(tank_scene(std::string("walls = \"") + text + "\"", block("[0,0]", "[0.2,0.2]")))
                  .tank.walls,
              value)
        << text;
}

TEST(SceneParse, RangeBoundsThatAreIncludedAreAccepted) {
  const Scene s = parse(with(R"(
[run]
snapshot_interval = 0
[resolution]
h_factor = 1.2
[material]
friction_angle = 0
cohesion = 0
viscosity = 0
[numerics]
cfl = 1
artificial_viscosity = 0
density_diffusion = 0
shifting_threshold = 0
shifting_coefficient = 0
boundary_layers = 10
[gravity]
g = 0
angle = 89.9
)"));
  EXPECT_EQ(s.resolution.h_factor, 1.2);
  EXPECT_EQ(s.numerics.cfl, 1.0);
  EXPECT_EQ(s.numerics.boundary_layers, 10);
  EXPECT_EQ(s.gravity.angle, 89.9);
  EXPECT_EQ(parse(with("[resolution]\nh_factor = 2.5")).resolution.h_factor, 2.5);
  EXPECT_EQ(parse(with("[numerics]\nshifting_threshold = 1.5")).numerics.shifting_threshold, 1.5);
  EXPECT_EQ(parse(with("[material]\nfriction_angle = 89.99")).material.friction_angle, 89.99);
  EXPECT_EQ(parse(scene3d(block("[0, 0, 0]", "[0.2, 0.1, 0.2]"))).run.dimension, 3);
}

TEST(SceneParse, EmptyAndInlineTablesAreFine) {
  EXPECT_EQ(parse(with("[run]\n[numerics]")).run, sph::RunConfig{});
  const Scene s = parse("material = {density = 2000, friction_angle = 30}\n" + kMinimal);
  EXPECT_EQ(s.material.density, 2000.0);
  EXPECT_EQ(s.material.friction_angle, 30.0);
}

TEST(SceneParse, BlockExactlyTwoParticlesWideIsAccepted) {
  // 0.02 = 2 dx exactly, and 0.3 - 0.1 = 0.19999999999999998 < 2 * 0.1 only by rounding.
  EXPECT_NO_THROW(parse(tank_scene("", block("[0.0, 0.0]", "[0.02, 0.02]"))));
  EXPECT_NO_THROW(parse("[resolution]\ndx = 0.1\n" + tank_scene("", block("[0.1, 0.1]", "[0.3, 0.3]"))));
}

TEST(SceneParse, BlocksThatOnlyTouchDoNotOverlap) {
  const Scene s = parse(tank_scene("", block("[0.0, 0.0]", "[0.2, 0.2]") +
                                           block("[0.2, 0.0]", "[0.4, 0.2]") +
                                           block("[0.0, 0.2]", "[0.2, 0.4]")));
  EXPECT_EQ(s.blocks.size(), 3u);
}

TEST(SceneParse, In3DBlocksSeparatedInYDoNotOverlap) {
  const Scene s = parse(scene3d(block("[0.0, 0.0, 0.0]", "[0.2, 0.04, 0.2]") +
                                block("[0.0, 0.06, 0.0]", "[0.2, 0.1, 0.2]")));
  EXPECT_EQ(s.blocks.size(), 2u);
}

TEST(SceneParse, BlockFillingTheWholeTankIsInside) {
  EXPECT_NO_THROW(parse(tank_scene("length = 1.0\nheight = 0.5", block("[0, 0]", "[1.0, 0.5]"))));
  EXPECT_NO_THROW(parse(scene3d(block("[0, 0, 0]", "[1.0, 0.1, 1.0]"))));
}

TEST(SceneParse, GaugesAtTheTankEndsAreAccepted) {
  const Scene s = parse(with("[[gauges]]\nname = \"a\"\ndistance = 0\n[[gauges]]\nname = \"b\"\ndistance = 1.0"));
  ASSERT_EQ(s.gauges.size(), 2u);
  EXPECT_EQ(s.gauges[1].distance, 1.0);
}

// ------------------------------------------------------------------------------------------
// SceneErrors: every kind of bad input gives one line naming the key, the value and what was
// expected.

struct ErrorCase {
  std::string name;      // test name suffix
  std::string text;      // the scene
  std::string key_value; // "material.friction_angle = 90": must be followed by ": expected"
  std::string what;      // another part of the message
  std::vector<std::string> overrides = {};
};

void PrintTo(const ErrorCase& c, std::ostream* os) { *os << c.name; }

class SceneErrors : public testing::TestWithParam<ErrorCase> {};

TEST_P(SceneErrors, MessageNamesKeyValueAndExpectation) {
  const ErrorCase& c = GetParam();
  const std::string msg = error_of(c.text, c.overrides);
  EXPECT_EQ(msg.find('\n'), std::string::npos) << "not one line: " << msg;
  EXPECT_EQ(msg.rfind("test.toml", 0), 0u) << msg;
  EXPECT_TRUE(contains(msg, ": " + c.key_value + ": expected ")) << msg;
  EXPECT_TRUE(contains(msg, c.what)) << msg;
}

std::string section(const std::string& table, const std::string& line) {
  return with("[" + table + "]\n" + line);
}

std::vector<ErrorCase> unknown_key_cases() {
  return {
      {"UnknownTable", with("[materials]\ndensity = 1"), "materials = {density = 1}",
       "expected one of the tables [run], [resolution], [material], [numerics], [gravity], "
       "[tank], [[blocks]], [[gauges]], [flume], [container], [[baffles]], [[check_dams]], "
       "[[flow_planes]] (did you mean material?)"},
      {"UnknownKeyMisspelt", section("material", "frictoin_angle = 30"),
       "material.frictoin_angle = 30", "(did you mean friction_angle?)"},
      {"UnknownKeyListsTheKnownOnes", section("run", "duration = 2"), "run.duration = 2",
       "expected one of the [run] keys dimension, model, measure_runout, crop_margin, end_time, "
       "output_interval, load_interval, load_window, snapshot_interval, checkpoint_interval, stop_at_rest, rest_fraction, "
       "rest_hold, runout_quantile"},
      {"KeyInTheWrongTable", section("run", "dx = 0.01"), "run.dx = 0.01",
       "(dx belongs in [resolution])"},
      {"TopLevelBareKey", "dx = 0.01\n" + kMinimal, "dx = 0.01", "(dx belongs in [resolution])"},
      {"UnknownSubtable", section("material.extra", "a = 1"), "material.extra = {a = 1}",
       "[material] keys"},
      {"UnknownKeyInBlock",
       tank_scene("", "[[blocks]]\nmin = [0, 0]\nmax = [0.2, 0.2]\ncolour = \"red\""),
       "blocks[0].colour = \"red\"", "one of the [[blocks]] keys min, max, velocity"},
      {"UnknownKeyInSecondBlock",
       tank_scene("", block("[0, 0]", "[0.2, 0.2]") +
                          "[[blocks]]\nmin = [0.4, 0]\nmax = [0.6, 0.2]\nvelocty = [0, 0]"),
       "blocks[1].velocty = [0, 0]", "(did you mean velocity?)"},
      {"UnknownKeyInGauge", with("[[gauges]]\nname = \"g\"\nposition = 0.5"),
       "gauges[0].position = 0.5", "one of the [[gauges]] keys name, distance"},
      {"UnknownTankKey", tank_scene("lenght = 1.0", block("[0, 0]", "[0.2, 0.2]")),
       "tank.lenght = 1.0", "(did you mean length?)"},
      {"FlumeAndTank", "[flume]\nlength = 10\n" + kMinimal, "tank = {height = 0.5, length = 1.0}",
       "expected no [tank] table: a scene has either [flume] or [tank]"},
      {"UnknownContainerKey", "[flume]\nlength = 10\n[container]\nwidth = 1\n",
       "container.width = 1", "one of the [container] keys length, volume, height"},
      {"ContainerWithoutFlume", kMinimal + "[container]\nlength = 1\n", "container = {length = 1}",
       "no [container] without a [flume] table"},
  };
}

std::vector<ErrorCase> type_cases() {
  return {
      {"StringForNumber", section("material", "density = \"2000\""), "material.density = \"2000\"",
       "expected a number > 0 (kg/m3)"},
      {"BoolForNumber", section("gravity", "g = true"), "gravity.g = true", "a number >= 0"},
      {"ArrayForNumber", section("resolution", "dx = [0.01]"), "resolution.dx = [0.01]",
       "a number > 0 (m)"},
      {"TableForNumber", section("run", "end_time = {a = 1}"), "run.end_time = {a = 1}",
       "a number > 0 (s)"},
      {"NanIsNotANumber", section("material", "density = nan"), "material.density = nan",
       "a number > 0"},
      {"InfIsNotFinite", section("run", "end_time = inf"), "run.end_time = inf", "a number > 0"},
      {"NumberForBool", section("numerics", "shifting = 1"), "numerics.shifting = 1",
       "expected true or false"},
      {"StringForBool", section("run", "stop_at_rest = \"yes\""), "run.stop_at_rest = \"yes\"",
       "true or false"},
      {"FloatForInt", section("numerics", "boundary_layers = 2.0"),
       "numerics.boundary_layers = 2.0", "expected an integer in [0, 10]"},
      {"FloatForDimension", section("run", "dimension = 2.0"), "run.dimension = 2.0",
       "expected 2 or 3"},
      {"StringForDimension", section("run", "dimension = \"3\""), "run.dimension = \"3\"",
       "2 or 3"},
      {"NumberForEnum", section("material", "model = 1"), "material.model = 1",
       "expected one of \"granular\", \"newtonian\""},
      {"NumberForGaugeName", with("[[gauges]]\nname = 5\ndistance = 0.5"), "gauges[0].name = 5",
       "expected a string"},
      {"StringForGaugeX", with("[[gauges]]\nname = \"g\"\ndistance = \"0.5\""), "gauges[0].distance = \"0.5\"",
       "a number"},
      {"BlockArrayTooShort", tank_scene("", block("[0.0]", "[0.2, 0.2]")), "blocks[0].min = [0.0]",
       "expected an array of 2 numbers [x, z] or 3 numbers [x, y, z] (m)"},
      {"BlockArrayTooLong", tank_scene("", block("[0, 0]", "[0.2, 0, 0.2, 1]")),
       "blocks[0].max = [0.2, 0, 0.2, 1]", "an array of 2 numbers [x, z] or 3 numbers"},
      {"BlockPairIn3D", scene3d(block("[0, 0]", "[0.2, 0.1, 0.2]")), "blocks[0].min = [0, 0]",
       "expected an array of 3 numbers [x, y, z] (m)"},
      {"BlockArrayOfStrings", tank_scene("", block("[\"a\", 0]", "[0.2, 0.2]")),
       "blocks[0].min = [\"a\", 0]", "an array of 2 numbers"},
      {"BlockNumberForArray", tank_scene("", block("0.0", "[0.2, 0.2]")), "blocks[0].min = 0.0",
       "an array of"},
      {"VelocityWrongType",
       tank_scene("", "[[blocks]]\nmin = [0, 0]\nmax = [0.2, 0.2]\nvelocity = 1.0"),
       "blocks[0].velocity = 1.0", "(m/s)"},
      {"TableIsANumber", "material = 5\n" + kMinimal, "material = 5", "expected a table [material]"},
      {"BlocksIsATable", "[tank]\n[blocks]\nmin = [0, 0]\nmax = [0.2, 0.2]\n",
       "blocks = {max = [0.2, 0.2], min = [0, 0]}", "expected an array of tables [[blocks]]"},
      {"BlockEntryIsNotATable", "blocks = [1]\n[tank]\n", "blocks[0] = 1",
       "expected a table (a [[blocks]] entry)"},
  };
}

// One case per key and bad value: "table", "key", value, the expected text.
struct RangeCase {
  const char* table;
  const char* key;
  const char* value;
  const char* expected;
};

std::vector<ErrorCase> range_cases() {
  const RangeCase cases[] = {
      {"run", "dimension", "1", "2 or 3"},
      {"run", "dimension", "4", "2 or 3"},
      {"run", "model", "\"partial\"", "one of \"auto\", \"full\""},
      {"run", "end_time", "0", "a number > 0 (s)"},
      {"run", "end_time", "-1.0", "a number > 0 (s)"},
      {"run", "output_interval", "0.0", "a number > 0 (s)"},
      {"run", "snapshot_interval", "-0.1", "a number >= 0 (s)"},
      {"run", "load_interval", "-0.001", "a number >= 0 (s)"},
      {"run", "checkpoint_interval", "-1.0", "a number >= 0 (s)"},
      {"run", "rest_fraction", "0.0", "a number in (0, 1)"},
      {"run", "rest_fraction", "1.0", "a number in (0, 1)"},
      {"run", "rest_hold", "0.0", "a number > 0 (s)"},
      {"resolution", "dx", "0.0", "a number > 0 (m)"},
      {"resolution", "dx", "-0.01", "a number > 0 (m)"},
      {"resolution", "h_factor", "1.1", "a number in [1.2, 2.5]"},
      {"resolution", "h_factor", "2.6", "a number in [1.2, 2.5]"},
      {"material", "model", "\"bingham\"", "one of \"granular\", \"newtonian\""},
      {"material", "density", "0.0", "a number > 0 (kg/m3)"},
      {"material", "density", "-1680", "a number > 0 (kg/m3)"},
      {"material", "friction_angle", "90", "a number in [0, 90) (deg)"},
      {"material", "friction_angle", "-1", "a number in [0, 90) (deg)"},
      {"material", "friction_angle", "95", "a number in [0, 90) (deg)"},
      {"material", "cohesion", "-1.0", "a number >= 0 (Pa)"},
      {"material", "viscosity", "-0.1", "a number >= 0 (Pa s)"},
      {"numerics", "sound_speed", "0.0", "a number > 0 (m/s)"},
      {"numerics", "cfl", "0.0", "a number in (0, 1]"},
      {"numerics", "cfl", "1.5", "a number in (0, 1]"},
      {"numerics", "artificial_viscosity", "-0.01", "a number >= 0"},
      {"numerics", "density_diffusion", "-0.1", "a number >= 0"},
      {"numerics", "shifting_threshold", "-0.1", "a number in [0, 1.5]"},
      {"numerics", "shifting_threshold", "1.6", "a number in [0, 1.5]"},
      {"numerics", "shifting_coefficient", "-1.0", "a number >= 0"},
      {"numerics", "strain_rate_floor", "0.0", "a number > 0 (1/s)"},
      {"numerics", "boundary_layers", "-1", "an integer in [0, 10]"},
      {"numerics", "boundary_layers", "11", "an integer in [0, 10]"},
      {"numerics", "density_bound", "0.0", "a number in (0, 1)"},
      {"numerics", "density_bound", "1.0", "a number in (0, 1)"},
      {"gravity", "g", "-9.81", "a number >= 0 (m/s2)"},
      {"gravity", "angle", "90.0", "a number in (-90, 90) (deg)"},
      {"gravity", "angle", "-90.0", "a number in (-90, 90) (deg)"},
  };
  std::vector<ErrorCase> out;
  for (const auto& c : cases) {
    std::string value = c.value;
    std::string tag;
    for (const char ch : value) tag += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
    out.push_back({std::string(c.table) + "_" + c.key + "_" + tag,
                   section(c.table, std::string(c.key) + " = " + value),
                   std::string(c.table) + "." + c.key + " = " + value, c.expected});
  }
  return out;
}

const std::string kBlock = block("[0, 0]", "[0.2, 0.2]");

std::vector<ErrorCase> tank_cases() {
  return {
      {"TankLengthZero", tank_scene("length = 0.0", kBlock), "tank.length = 0.0",
       "a number > 0 (m)"},
      {"TankLengthNegative", tank_scene("length = -1.0", kBlock), "tank.length = -1.0",
       "a number > 0 (m)"},
      {"TankHeightZero", tank_scene("height = 0.0", kBlock), "tank.height = 0.0",
       "a number > 0 (m)"},
      {"TankHeightNegative", tank_scene("height = -0.5", kBlock), "tank.height = -0.5",
       "a number > 0 (m)"},
      {"TankWidthZeroIn3D", tank_scene("width = 0.0", block("[0,0,0]", "[0.2,0.1,0.2]"), 3),
       "tank.width = 0.0", "a number > 0 (m) in 3D"},
      {"TankWidthNegativeIn3D", tank_scene("width = -0.1", block("[0,0,0]", "[0.2,0.1,0.2]"), 3),
       "tank.width = -0.1", "a number > 0 (m) in 3D"},
      {"TankFloorUnknown", tank_scene("floor = \"slip\"", kBlock), "tank.floor = \"slip\"",
       "expected one of \"no-slip\", \"free-slip\", \"coulomb\""},
      {"TankFloorOpenIsNotAFloor", tank_scene("floor = \"open\"", kBlock), "tank.floor = \"open\"",
       "one of \"no-slip\", \"free-slip\", \"coulomb\""},
      {"TankWallsUnknown", tank_scene("walls = \"coulomb\"", kBlock), "tank.walls = \"coulomb\"",
       "expected one of \"no-slip\", \"free-slip\", \"open\""},
      {"TankWallsUnderscore", tank_scene("walls = \"no_slip\"", kBlock),
       "tank.walls = \"no_slip\"", "one of \"no-slip\", \"free-slip\", \"open\""},
      {"FloorFrictionAngle90", tank_scene("floor_friction_angle = 90", kBlock),
       "tank.floor_friction_angle = 90", "a number in [0, 90) (deg)"},
      {"FloorFrictionAngleNegative", tank_scene("floor_friction_angle = -1", kBlock),
       "tank.floor_friction_angle = -1", "a number in [0, 90) (deg)"},
      {"FloorFrictionAngle95", tank_scene("floor_friction_angle = 95.0", kBlock),
       "tank.floor_friction_angle = 95.0", "a number in [0, 90) (deg)"},
      {"PeriodicNotBool", tank_scene("periodic_x = \"true\"", kBlock),
       "tank.periodic_x = \"true\"", "true or false"},
  };
}

std::vector<ErrorCase> geometry_cases() {
  return {
      {"NoTank", "[[blocks]]\nmin = [0, 0]\nmax = [0.2, 0.2]\n", "tank = (missing)",
       "expected a [tank] table"},
      {"NoBlocks", "[tank]\nlength = 1.0\n", "blocks = (missing)",
       "expected at least one [[blocks]] entry"},
      {"EmptyBlocksArray", "blocks = []\n[tank]\n", "blocks = []", "at least one [[blocks]] entry"},
      {"BlockMissingMin", tank_scene("", "[[blocks]]\nmax = [0.2, 0.2]"),
       "blocks[0].min = (missing)", "an array of 2 numbers"},
      {"BlockMissingMax", tank_scene("", "[[blocks]]\nmin = [0, 0]"), "blocks[0].max = (missing)",
       "an array of 2 numbers"},
      {"BlockZeroWidthInX", tank_scene("", block("[0.2, 0.0]", "[0.2, 0.3]")),
       "blocks[0].max = [0.2, 0.3]", "max > min = [0.2, 0.0] in x and z: the block has zero volume"},
      {"BlockInvertedInZ", tank_scene("", block("[0.0, 0.3]", "[0.2, 0.1]")),
       "blocks[0].max = [0.2, 0.1]", "zero volume"},
      {"BlockZeroWidthInYIn3D", scene3d(block("[0, 0.05, 0]", "[0.2, 0.05, 0.2]")),
       "blocks[0].max = [0.2, 0.05, 0.2]", "in x, y and z: the block has zero volume"},
      {"SecondBlockZeroVolume", tank_scene("", kBlock + block("[0.5, 0.2]", "[0.4, 0.3]")),
       "blocks[1].max = [0.4, 0.3]", "zero volume"},
      {"BlockBelowZeroInX", tank_scene("", block("[-0.1, 0.0]", "[0.2, 0.2]")),
       "blocks[0].min = [-0.1, 0.0]", "a point inside the tank, [0, 1] x [0, 1] in (x, z)"},
      {"BlockBelowTheFloor", tank_scene("", block("[0.0, -0.01]", "[0.2, 0.2]")),
       "blocks[0].min = [0.0, -0.01]", "inside the tank"},
      {"BlockPastTheTankEnd", tank_scene("length = 1.0", block("[0.8, 0.0]", "[1.2, 0.2]")),
       "blocks[0].max = [1.2, 0.2]", "inside the tank, [0, 1] x [0, 1]"},
      {"BlockAboveTheTank", tank_scene("height = 0.5", block("[0.0, 0.0]", "[0.2, 0.6]")),
       "blocks[0].max = [0.2, 0.6]", "inside the tank, [0, 1] x [0, 0.5] in (x, z)"},
      {"BlockWiderThanTheTankIn3D", scene3d(block("[0, 0, 0]", "[0.2, 0.15, 0.2]")),
       "blocks[0].max = [0.2, 0.15, 0.2]",
       "a point inside the tank, [0, 1] x [0, 0.1] x [0, 1] in (x, y, z)"},
      {"BlockNegativeYIn3D", scene3d(block("[0, -0.05, 0]", "[0.2, 0.05, 0.2]")),
       "blocks[0].min = [0.0, -0.05, 0.0]", "inside the tank"},
      {"BlockNarrowerThanTwoParticlesInX", tank_scene("", block("[0.0, 0.0]", "[0.015, 0.2]")),
       "resolution.dx = 0.01",
       "at most 0.0075 (m): blocks[0] is 0.015 m wide in x, narrower than 2 particles at this dx"},
      {"BlockNarrowerThanTwoParticlesInZ",
       "[resolution]\ndx = 0.05\n" + tank_scene("", kBlock + block("[0.5, 0.0]", "[0.7, 0.05]")),
       "resolution.dx = 0.05", "blocks[1] is 0.05 m wide in z, narrower than 2 particles at this dx"},
      {"BlockNarrowerThanTwoParticlesInYIn3D", scene3d(block("[0, 0.0, 0]", "[0.2, 0.015, 0.2]")),
       "resolution.dx = 0.01", "wide in y, narrower than 2 particles at this dx"},
      {"BlocksOverlap", tank_scene("", kBlock + block("[0.1, 0.1]", "[0.3, 0.3]")),
       "blocks[1] = {min = [0.1, 0.1], max = [0.3, 0.3]}",
       "expected a block that does not overlap blocks[0] = {min = [0.0, 0.0], max = [0.2, 0.2]}"},
      {"BlockInsideAnother", tank_scene("", block("[0, 0]", "[0.5, 0.5]") +
                                                block("[0.7, 0]", "[0.9, 0.2]") +
                                                block("[0.1, 0.1]", "[0.3, 0.3]")),
       "blocks[2] = {min = [0.1, 0.1], max = [0.3, 0.3]}", "does not overlap blocks[0]"},
      {"BlocksOverlapIn2DDespiteDifferentY",
       tank_scene("", block("[0, 0, 0]", "[0.2, 0.1, 0.2]") + block("[0.1, 0.5, 0.1]", "[0.3, 0.6, 0.3]")),
       "blocks[1] = {min = [0.1, 0.1], max = [0.3, 0.3]}", "does not overlap blocks[0]"},
      {"BlocksOverlapIn3D",
       scene3d(block("[0, 0, 0]", "[0.2, 0.06, 0.2]") + block("[0.1, 0.04, 0.1]", "[0.3, 0.1, 0.3]")),
       "blocks[1] = {min = [0.1, 0.04, 0.1], max = [0.3, 0.1, 0.3]}", "does not overlap blocks[0]"},
  };
}

std::vector<ErrorCase> gauge_cases() {
  return {
      {"GaugeEmptyName", with("[[gauges]]\nname = \"\"\ndistance = 0.5"), "gauges[0].name = \"\"",
       "expected a non-empty name"},
      {"GaugeDuplicateName",
       with("[[gauges]]\nname = \"g1\"\ndistance = 0.2\n[[gauges]]\nname = \"g2\"\ndistance = 0.4\n"
            "[[gauges]]\nname = \"g1\"\ndistance = 0.6"),
       "gauges[2].name = \"g1\"", "expected a unique name (gauges[0] has the same name)"},
      {"GaugeNameWithSpace", with("[[gauges]]\nname = \"g 1\"\ndistance = 0.5"), "gauges[0].name = \"g 1\"",
       "letters, digits, '_' and '-'"},
      {"GaugeNameWithDot", with("[[gauges]]\nname = \"a.b\"\ndistance = 0.5"), "gauges[0].name = \"a.b\"",
       "it becomes a key in summary.toml"},
      {"GaugeMissingName", with("[[gauges]]\ndistance = 0.5"), "gauges[0].name = (missing)", "a string"},
      {"GaugeMissingX", with("[[gauges]]\nname = \"g\""), "gauges[0].distance = (missing)", "a number"},
      {"GaugeBeforeTheTank", with("[[gauges]]\nname = \"g\"\ndistance = -0.1"), "gauges[0].distance = -0.1",
       "expected a number in [0, 1] (m, inside the tank length)"},
      {"GaugePastTheTank", with("[[gauges]]\nname = \"a\"\ndistance = 0.5\n[[gauges]]\nname = \"b\"\ndistance = 1.5"),
       "gauges[1].distance = 1.5", "a number in [0, 1]"},
  };
}

std::string case_name(const testing::TestParamInfo<ErrorCase>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(SceneUnknownKeys, SceneErrors, testing::ValuesIn(unknown_key_cases()),
                         case_name);
INSTANTIATE_TEST_SUITE_P(SceneTypes, SceneErrors, testing::ValuesIn(type_cases()), case_name);
INSTANTIATE_TEST_SUITE_P(SceneRanges, SceneErrors, testing::ValuesIn(range_cases()), case_name);
INSTANTIATE_TEST_SUITE_P(SceneTank, SceneErrors, testing::ValuesIn(tank_cases()), case_name);
INSTANTIATE_TEST_SUITE_P(SceneGeometry, SceneErrors, testing::ValuesIn(geometry_cases()),
                         case_name);
INSTANTIATE_TEST_SUITE_P(SceneGauges, SceneErrors, testing::ValuesIn(gauge_cases()), case_name);

// The flume: structures outside it or overlapping, baffles too wide or too close, a container
// too small, a resolution too coarse for a structure, a gauge inside a structure.
const std::string kFlumeScene = R"(
[resolution]
dx = 0.01
[flume]
slope = 26.0
length = 5.0
width = 0.2
[container]
length = 0.8
volume = 0.0595
height = 0.6
)";

std::string baffle_row(const std::string& distance, const std::string& centres,
                       const std::string& width = "0.02", const std::string& height = "0.12") {
  return "[[baffles]]\ndistance = " + distance + "\nheight = " + height + "\nwidth = " + width +
         "\nthickness = 0.02\ncentres = " + centres + "\n";
}

std::vector<ErrorCase> flume_cases() {
  const std::string dam = "[[check_dams]]\ndistance = 0.8\nheight = 0.12\nthickness = 0.08\n";
  return {
      {"BaffleBeyondTheFlumeEnd", kFlumeScene + baffle_row("4.99", "[0.1]"),
       "baffles[0].distance = 4.99", "the row must end on the flume"},
      {"BaffleBeforeTheGate", kFlumeScene + baffle_row("-0.1", "[0.1]"), "baffles[0].distance = -0.1",
       "a number >= 0"},
      {"BaffleCentreOutsideTheFlume", kFlumeScene + baffle_row("0.8", "[0.1, 0.25]"),
       "baffles[0].centres[1] = 0.25", "a number in [0, 0.2]"},
      {"BafflesWiderThanTheFlume", kFlumeScene + baffle_row("0.8", "[0.1]", "0.3"),
       "baffles[0].width = 0.3", "at most the flume width 0.2"},
      {"BaffleCentresCloserThanAWidth", kFlumeScene + baffle_row("0.8", "[0.05, 0.06]"),
       "baffles[0].centres[1] = 0.06", "at least one width (0.02 m) from centres[0] = 0.05"},
      {"BaffleTallerThanTheWalls", kFlumeScene + baffle_row("0.8", "[0.1]", "0.02", "0.6"),
       "baffles[0].height = 0.6", "at most the wall height 0.5"},
      {"OverlappingRows", kFlumeScene + baffle_row("0.8", "[0.1]") + baffle_row("0.81", "[0.11]"),
       "baffles[1].centres[0] = x in [0.81, 0.83], y in [0.1, 0.12]", "does not overlap baffles[0].centres[0]"},
      {"BaffleOnACheckDam", kFlumeScene + dam + baffle_row("0.85", "[0.1]"),
       "check_dams[0] = x in [0.8, 0.88], y in [0, 0.2]", "does not overlap baffles[0].centres[0]"},
      {"DamBeyondTheFlumeEnd",
       kFlumeScene + "[[check_dams]]\ndistance = 4.95\nheight = 0.12\nthickness = 0.08\n",
       "check_dams[0].distance = 4.95", "the dam must stand on the flume"},
      {"ContainerTooSmall", kFlumeScene, "container.volume = 0.0595", "at most", {"container.height=0.4"}},
      {"BaffleTooThinForDx", kFlumeScene + baffle_row("0.8", "[0.1]"), "resolution.dx = 0.015",
       "baffles[0] is 0.02 m thick, less than 2 particles", {"resolution.dx=0.015"}},
      {"DamTooThinForDx",
       kFlumeScene + "[[check_dams]]\ndistance = 0.8\nheight = 0.12\nthickness = 0.015\n",
       "resolution.dx = 0.01", "check_dams[0] is 0.015 m thick"},
      {"GaugeInsideAStructure", kFlumeScene + dam + "[[gauges]]\nname = \"g\"\ndistance = 0.82\n",
       "gauges[0].distance = 0.82", "outside the structures: check_dams[0] spans [0.8, 0.88]"},
      {"GaugePastTheRunOut", kFlumeScene + "[[gauges]]\nname = \"g\"\ndistance = 9.5\n",
       "gauges[0].distance = 9.5", "on the slope or the run-out floor"},
      {"CoulombWallsIn2D", kFlumeScene, "run.dimension = 2", "Coulomb side walls make the flow vary",
       {"flume.walls=coulomb", "run.dimension=2"}},
      {"WallFrictionAngle90", kFlumeScene, "flume.wall_friction_angle = 90", "[0, 90)",
       {"flume.walls=coulomb", "flume.wall_friction_angle=90"}},
      {"BafflesIn2D", kFlumeScene + baffle_row("0.8", "[0.1]"), "run.dimension = 2",
       "baffles break the uniformity", {"run.dimension=2"}},
      {"GravityInAFlume", kFlumeScene + "[gravity]\ng = 9.81\n", "gravity = {g = 9.81}",
       "no [gravity] in a [flume] scene"},
  };
}
INSTANTIATE_TEST_SUITE_P(SceneFlume, SceneErrors, testing::ValuesIn(flume_cases()), case_name);

// The key reference (sph keys --markdown, docs/user/scenes.md) lists every table and key that
// resolved.toml writes, each in its table's section, with the default of the struct.
TEST(SceneKeys, ReferenceListsEveryKeyThatResolvedTomlWrites) {
  const std::string ref = sph::keys_markdown();
  const std::string flume = kFlumeScene + baffle_row("1.0", "[0.1]") +
                            "[[check_dams]]\ndistance = 2.0\nheight = 0.1\nthickness = 0.05\n"
                            "[[flow_planes]]\nname = \"p1\"\ndistance = 3.0\n"
                            "[[gauges]]\nname = \"g1\"\ndistance = 0.5\n";
  const std::string tank = with("[[gauges]]\nname = \"g1\"\ndistance = 0.5\n");
  std::size_t keys = 0;
  for (const std::string& text : {flume, tank}) {
    std::istringstream lines(sph::to_toml(parse(text)));
    std::string line, section;
    while (std::getline(lines, line)) {
      if (line.starts_with("[")) {
        const std::string title = "\n## " + line + "\n";
        ASSERT_TRUE(contains(ref, title)) << line;
        section = ref.substr(ref.find(title) + 1);
        section = section.substr(0, section.find("\n## "));
      } else if (const auto eq = line.find(" = "); eq != std::string::npos && !line.starts_with("#")) {
        const std::string key = line.substr(0, eq);
        EXPECT_TRUE(contains(section, "| `" + key + "` |")) << key << " in " << section.substr(0, 20);
        ++keys;
      }
    }
  }
  EXPECT_GT(keys, 60u);
  // Defaults and ranges come from the schema: h_factor = 1.75 in [1.2, 2.5], friction in [0, 90).
  EXPECT_TRUE(contains(ref, "| `h_factor` | - | `1.75` | a number in [1.2, 2.5] |")) << ref;
  EXPECT_TRUE(contains(ref, "| `friction_angle` | deg | `27.5` | a number in [0, 90) |")) << ref;
  EXPECT_TRUE(contains(ref, "| `centres` | m | required |")) << ref;
}

TEST(SceneSyntax, ParserErrorGivesTheLineNumber) {
  const std::string msg = error_of("[run]\nend_time = 1.0\nfoo = = 2\n");
  EXPECT_EQ(msg.rfind("test.toml: line 3, column", 0), 0u) << msg;
  EXPECT_TRUE(contains(msg, "expected valid TOML")) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
}

TEST(SceneSyntax, DuplicateKeyIsASyntaxError) {
  const std::string msg = error_of("[tank]\nlength = 1.0\n\nlength = 2.0\n");
  EXPECT_EQ(msg.rfind("test.toml: line 4", 0), 0u) << msg;
}

TEST(SceneSyntax, UnterminatedStringIsASyntaxError) {
  const std::string msg = error_of(kMinimal + "[material]\nmodel = \"granular\n");
  const auto line = std::count(kMinimal.begin(), kMinimal.end(), '\n') + 2;
  EXPECT_TRUE(contains(msg, "test.toml: line " + std::to_string(line) + ",")) << msg;
  EXPECT_TRUE(contains(msg, "expected valid TOML")) << msg;
}

TEST(SceneSyntax, EmptyTextLacksTheTank) {
  EXPECT_TRUE(contains(error_of(""), "test.toml: tank = (missing): expected a [tank] table"));
}

TEST(SceneErrorsOrder, FirstProblemInSchemaOrderIsReported) {
  // Two problems: [run] is read before [material], so the run error is the one reported.
  const std::string msg = error_of(with("[material]\ndensity = -1\n[run]\nend_time = 0"));
  EXPECT_TRUE(contains(msg, "run.end_time = 0")) << msg;
}

// ------------------------------------------------------------------------------------------
// SceneOverrides: --set key=value, applied to the TOML tree before validation.

TEST(SceneOverrides, SetNumbersBoolsStringsAndArrays) {
  const Scene s = parse(kMinimal + "[[gauges]]\nname = \"a\"\ndistance = 0.1\n[[gauges]]\nname = \"b\"\ndistance = 0.2\n",
                        {"material.friction_angle=30", "numerics.strain_rate_floor=2.5e-3",
                         "numerics.shifting=false", "tank.floor=\"free-slip\"",
                         "blocks[0].max=[0.2,0,0.4]", "gauges[1].distance=0.5", "run.dimension=2"});
  EXPECT_EQ(s.material.friction_angle, 30.0);
  EXPECT_EQ(s.numerics.strain_rate_floor, 2.5e-3);
  EXPECT_FALSE(s.numerics.shifting);
  EXPECT_EQ(s.tank.floor, WallKind::free_slip);
  EXPECT_EQ(s.blocks[0].max, (Vec3{0.2, 0.0, 0.4}));
  EXPECT_EQ(s.gauges[1].distance, 0.5);
  EXPECT_EQ(s.gauges[0].distance, 0.1);
}

TEST(SceneOverrides, BareWordIsTakenAsAString) {
  const Scene s = parse(kMinimal, {"tank.floor=coulomb", "tank.walls=no-slip", "run.model=full"});
  EXPECT_EQ(s.tank.floor, WallKind::coulomb);
  EXPECT_EQ(s.tank.walls, WallKind::no_slip);
  EXPECT_EQ(s.run.model, ModelChoice::full);
}

TEST(SceneOverrides, InsertsKeysAndTablesAbsentFromTheFile) {
  const Scene s = parse(kMinimal, {"run.end_time=3", "gravity.angle=12.5", "tank.width=0.3"});
  EXPECT_EQ(s.run.end_time, 3.0);
  EXPECT_EQ(s.gravity.angle, 12.5);
  EXPECT_EQ(s.tank.width, 0.3);
  EXPECT_EQ(s.tank.length, 1.0);  // the rest of [tank] is kept
}

TEST(SceneOverrides, IndexOnePastTheEndAppendsAnEntry) {
  const Scene s = parse(kMinimal, {"blocks[1].min=[0.5, 0.0]", "blocks[1].max=[0.7, 0.2]",
                                   "gauges[0].name=\"g\"", "gauges[0].distance=0.9"});
  ASSERT_EQ(s.blocks.size(), 2u);
  EXPECT_EQ(s.blocks[1].min, (Vec3{0.5, 0.0, 0.0}));
  ASSERT_EQ(s.gauges.size(), 1u);
  EXPECT_EQ(s.gauges[0].name, "g");
}

TEST(SceneOverrides, AppliedBeforeValidation) {
  // A bad file value is fixed by an override ...
  EXPECT_EQ(parse(with("[material]\nfriction_angle = 95"), {"material.friction_angle=30"})
                .material.friction_angle,
            30.0);
  // ... dimension 3 read from an override changes how blocks are read ...
  const std::string msg = error_of(kMinimal, {"run.dimension=3"});
  EXPECT_TRUE(contains(msg, "test.toml: blocks[0].min = [0.0, 0.0]: expected an array of 3 numbers"))
      << msg;
  // ... and a bad override is reported like a bad file value, marked as coming from --set.
  const std::string bad = error_of(kMinimal, {"material.friction_angle=95"});
  EXPECT_EQ(bad, "test.toml (--set): material.friction_angle = 95: expected a number in [0, 90) (deg)");
}

TEST(SceneOverrides, LaterOverrideWins) {
  EXPECT_EQ(parse(kMinimal, {"material.density=1000", "material.density=2000"}).material.density,
            2000.0);
}

TEST(SceneOverrides, WhitespaceAroundKeyAndValueIsIgnored) {
  EXPECT_EQ(parse(kMinimal, {"  material.density = 2000  "}).material.density, 2000.0);
}

struct OverrideErrorCase {
  std::string name;
  std::string override_text;
  std::string key_value;
  std::string what;
};

void PrintTo(const OverrideErrorCase& c, std::ostream* os) { *os << c.name; }

class SceneOverrideErrors : public testing::TestWithParam<OverrideErrorCase> {};

TEST_P(SceneOverrideErrors, MessageNamesTheKey) {
  const OverrideErrorCase& c = GetParam();
  const std::string msg = error_of(kMinimal, {c.override_text});
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  EXPECT_EQ(msg.rfind("test.toml (--set): ", 0), 0u) << msg;
  EXPECT_TRUE(contains(msg, ": " + c.key_value + ": expected ")) << msg;
  EXPECT_TRUE(contains(msg, c.what)) << msg;
}

INSTANTIATE_TEST_SUITE_P(
    SceneSet, SceneOverrideErrors,
    testing::ValuesIn(std::vector<OverrideErrorCase>{
        {"UnknownKey", "material.frictoin_angle=30", "material.frictoin_angle = 30",
         "one of the [material] keys model, density, friction_angle, cohesion, viscosity (did "
         "you mean friction_angle?)"},
        {"UnknownTable", "materials.density=1", "materials.density = 1",
         "one of the tables [run]"},
        {"UnknownKeyInBlock", "blocks[0].colour=1", "blocks[0].colour = 1",
         "one of the [[blocks]] keys min, max, velocity"},
        {"NoEquals", "material.density", "material.density = (no '=')", "key=value"},
        {"NoKey", "=30", "(no key) = 30", "key=value"},
        {"BadIndex", "blocks[x].max=[0,0]", "blocks[x].max = [0,0]", "a dotted key"},
        {"EmptySegment", "material..density=1", "material..density = 1", "a dotted key"},
        {"MissingIndex", "blocks.max=[0,0]", "blocks.max = [0,0]", "an entry index, as in blocks[0].max"},
        {"IndexOnATable", "material[0].density=1", "material[0].density = 1",
         "no index: [material] is a single table"},
        {"IndexTooFar", "blocks[5].max=[0.2,0.2]", "blocks[5].max = [0.2,0.2]",
         "an index from 0 to 1 (1 appends a new [[blocks]] entry)"},
        {"GaugeIndexTooFar", "gauges[1].distance=0.5", "gauges[1].distance = 0.5", "an index from 0 to 0"},
        {"SectionOnly", "material=5", "material = 5", "a key of the form material.KEY"},
        {"BareKey", "dx=0.01", "dx = 0.01", "(dx belongs in [resolution])"},
        {"TooDeep", "material.density.x=1", "material.density.x = 1", "a key of the form material.KEY"},
        {"FlumeOnATank", "flume.length=10", "flume.length = 10",
         "[flume] needs a [flume] scene, and this is a [tank] scene"},
        {"NotATomlValue", "material.density=1 2", "material.density = 1 2", "a TOML value"},
        {"UnclosedArray", "blocks[0].max=[0.2,", "blocks[0].max = [0.2,", "a TOML value"},
        {"TwoValues", "material.density=1\nfoo = 2", "material.density = 1 foo = 2",
         "a single TOML value"},
        {"EmptyValue", "material.density=", "material.density = ", "a TOML value"},
        {"WrongTypeAfterOverride", "material.density=heavy", "material.density = \"heavy\"",
         "a number > 0 (kg/m3)"},
        {"RangeAfterOverride", "numerics.cfl=2", "numerics.cfl = 2", "a number in (0, 1]"},
        {"ValueKeepsItsEquals", "tank.floor=\"a=b\"", "tank.floor = \"a=b\"",
         "one of \"no-slip\", \"free-slip\", \"coulomb\""},
    }),
    [](const testing::TestParamInfo<OverrideErrorCase>& info) { return info.param.name; });

TEST(SceneOverrides, SettingIntoANonTableIsReportedAtTheFileKey) {
  const std::string msg = error_of("material = 5\n" + kMinimal, {"material.density=1000"});
  EXPECT_EQ(msg, "test.toml: material = 5: expected a table [material]");
}

// ------------------------------------------------------------------------------------------
// SceneToToml: the resolved scene as TOML.

Scene nontrivial_scene() {
  Scene s;
  s.run.dimension = 3;
  s.run.model = ModelChoice::full;
  s.run.end_time = 0.1 + 0.2;  // 0.30000000000000004
  s.run.output_interval = 1.0 / 3.0;
  s.run.snapshot_interval = 0.0;
  s.run.stop_at_rest = true;
  s.run.rest_fraction = 0.012345678901234567;
  s.run.rest_hold = 1e-3;
  s.resolution.dx = 0.0025;
  s.resolution.h_factor = 1.3;
  s.material.model = MaterialModel::newtonian;
  s.material.density = 2650.5;
  s.material.friction_angle = 33.123456789;
  s.material.cohesion = 1e5;
  s.material.viscosity = 8.9e-4;
  s.numerics.sound_speed = 123456.789;
  s.numerics.cfl = 0.15;
  s.numerics.artificial_viscosity = 0.0;
  s.numerics.density_diffusion = 0.2;
  s.numerics.shifting = false;
  s.numerics.shifting_threshold = 1.1;
  s.numerics.shifting_coefficient = 2.0;
  s.numerics.strain_rate_floor = 1e-12;
  s.numerics.boundary_layers = 7;
  s.numerics.density_bound = 0.3;
  s.gravity.g = 9.80665;
  s.gravity.angle = -17.5;
  s.tank.length = 3.0;
  s.tank.width = 0.25;
  s.tank.height = 0.75;
  s.tank.floor = WallKind::coulomb;
  s.tank.floor_friction_angle = 0.0;
  s.tank.walls = WallKind::open;
  s.tank.periodic_x = true;
  s.blocks.push_back({{0, 0, 0}, {0.5, 0.25, 0.3}, {1.5, -0.25, 0.0}});
  s.blocks.push_back({{0.5, 0, 0}, {0.7, 0.1, 0.1 + 0.2}, {}});
  s.blocks.push_back({{2.0, 0.125, 0.5}, {2.0 + 1.0 / 7.0, 0.25, 0.75}, {0, 0, -1e-7}});
  s.gauges.push_back({"upstream", 0.0});
  s.gauges.push_back({"g_2", 1.0 / 3.0});
  s.gauges.push_back({"toe", 3.0});
  return s;
}

TEST(SceneToToml, RoundTripsANonTrivialSceneExactly) {
  const Scene s = nontrivial_scene();
  const Scene back = parse(sph::to_toml(s));
  EXPECT_EQ(back.run, s.run);
  EXPECT_EQ(back.resolution, s.resolution);
  EXPECT_EQ(back.material, s.material);
  EXPECT_EQ(back.numerics, s.numerics);
  EXPECT_EQ(back.gravity, s.gravity);
  EXPECT_EQ(back.tank, s.tank);
  ASSERT_EQ(back.blocks.size(), s.blocks.size());
  for (std::size_t i = 0; i < s.blocks.size(); ++i) EXPECT_EQ(back.blocks[i], s.blocks[i]) << i;
  ASSERT_EQ(back.gauges.size(), s.gauges.size());
  for (std::size_t i = 0; i < s.gauges.size(); ++i) EXPECT_EQ(back.gauges[i], s.gauges[i]) << i;
  EXPECT_EQ(back, s);  // every field, name (empty) included
  EXPECT_EQ(back.run.end_time, 0.30000000000000004);
}

TEST(SceneToToml, RoundTripsParsedScenes) {
  for (const std::string& text : {kMinimal, kFull3D, tank_scene("", block("[0.1, 7, 0.2]", "[0.3, -1, 0.4]"))}) {
    const Scene s = parse(text);
    EXPECT_EQ(parse(sph::to_toml(s)), s) << text;
  }
}

TEST(SceneToToml, OutputIsStable) {
  const std::string once = sph::to_toml(nontrivial_scene());
  EXPECT_EQ(sph::to_toml(parse(once)), once);
}

TEST(SceneToToml, WritesEveryKeyInSchemaOrderWithAComment) {
  const std::string out = sph::to_toml(parse(kMinimal));
  const std::vector<std::string> expected_order = {
      "[run]", "\ndimension = 2 ", "\nmodel = \"auto\" ", "\nend_time = 1.0 ",
      "\noutput_interval = 0.01 ", "\nsnapshot_interval = 0.1 ", "\ncheckpoint_interval = 0.0 ", "\nstop_at_rest = false ",
      "\nrest_fraction = 0.01 ", "\nrest_hold = 0.2 ", "[resolution]", "\ndx = 0.01 ",
      "\nh_factor = 1.75 ", "[material]", "\nmodel = \"granular\" ", "\ndensity = 1680.0 ",
      "\nfriction_angle = 27.5 ", "\ncohesion = 0.0 ", "\nviscosity = 0.0 ", "[numerics]",
      "\nsound_speed = 35.0 ", "\ncfl = 0.2 ", "\nartificial_viscosity = 0.04 ",
      "\ndensity_diffusion = 0.1 ", "\nshifting = true ", "\nshifting_threshold = 0.8 ",
      "\nshifting_surface = 0.95 ", "\nshifting_coefficient = 1.0 ", "\nstrain_rate_floor = 1e-09 ", "\nboundary_layers = 0 ",
      "\ndensity_bound = 0.5 ", "[gravity]", "\ng = 9.81 ", "\nangle = 0.0 ", "[tank]",
      "\nlength = 1.0 ", "\nwidth = 0.1 ", "\nheight = 0.5 ", "\nfloor = \"no-slip\" ",
      "\nfloor_friction_angle = 21.8 ", "\nwalls = \"free-slip\" ", "\nperiodic_x = false ",
      "[[blocks]]", "\nmin = [0.0, 0.0, 0.0] ", "\nmax = [0.2, 0.0, 0.3] ",
      "\nvelocity = [0.0, 0.0, 0.0] "};
  std::size_t pos = 0;
  for (const auto& part : expected_order) {
    const std::size_t at = out.find(part, pos);
    ASSERT_NE(at, std::string::npos) << "missing or out of order: " << part << "\n" << out;
    pos = at + part.size();
  }
  std::istringstream lines(out);
  std::string line;
  int key_lines = 0;
  while (std::getline(lines, line)) {
    if (line.find(" = ") == std::string::npos) continue;
    ++key_lines;
    const auto hash = line.find(" # ");
    ASSERT_NE(hash, std::string::npos) << "no comment: " << line;
    EXPECT_GT(line.size(), hash + 3) << "empty comment: " << line;
  }
  EXPECT_EQ(key_lines, 14 + 2 + 5 + 13 + 2 + 7 + 3);
}

TEST(SceneToToml, UnitCommentsAreWritten) {
  const std::string out = sph::to_toml(parse(kMinimal));
  for (const char* line_start : {"friction_angle = 27.5", "density = 1680.0", "end_time = 1.0",
                                 "dx = 0.01", "g = 9.81"}) {
    const auto at = out.find(std::string("\n") + line_start);
    ASSERT_NE(at, std::string::npos) << line_start;
    const std::string line = out.substr(at + 1, out.find('\n', at + 1) - at - 1);
    EXPECT_TRUE(contains(line, "# ")) << line;
  }
  EXPECT_TRUE(contains(out, "# deg")) << out;
  EXPECT_TRUE(contains(out, "# kg/m3")) << out;
  EXPECT_TRUE(contains(out, "# s")) << out;
  EXPECT_TRUE(contains(out, "# m, initial particle spacing")) << out;
}

TEST(SceneToToml, WritesGaugesAndNamesTheScene) {
  Scene s = nontrivial_scene();
  s.name = "column_collapse";
  const std::string out = sph::to_toml(s);
  EXPECT_EQ(out.rfind("# Resolved scene \"column_collapse\"", 0), 0u) << out;
  EXPECT_TRUE(contains(out, "[[gauges]]\nname = \"upstream\"")) << out;
  EXPECT_LT(out.find("[[blocks]]"), out.find("[[gauges]]"));
  EXPECT_EQ(parse(out).name, "");  // the name comes from the file stem, not the text
}

TEST(SceneToToml, EveryWrittenKeyCanBeSetWithAnOverride) {
  // The --set schema and the to_toml keys are the same: feed every line of a resolved scene
  // back as an override of the minimal scene and get the same scene.
  const Scene s = parse(with("[[gauges]]\nname = \"g\"\ndistance = 0.25"));
  Scene changed = s;
  changed.material.friction_angle = 31.0;
  const std::string out = sph::to_toml(changed);
  std::vector<std::string> overrides;
  std::istringstream lines(out);
  std::string line, table;
  while (std::getline(lines, line)) {
    if (line.starts_with("[[")) {
      table = line.substr(2, line.size() - 4) + "[0]";
    } else if (line.starts_with("[")) {
      table = line.substr(1, line.size() - 2);
    } else if (const auto eq = line.find(" = "); eq != std::string::npos) {
      overrides.push_back(table + "." + line.substr(0, line.find(" # ")));
    }
  }
  EXPECT_EQ(overrides.size(), 14u + 2 + 5 + 13 + 2 + 7 + 3 + 2);
  EXPECT_EQ(parse(kMinimal, overrides), changed);
}

// ------------------------------------------------------------------------------------------
// SceneLoad: files.

class SceneLoad : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(testing::TempDir()) /
           ("scene_load_" + std::string(testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string write(const std::string& file, const std::string& text) {
    const auto path = dir_ / file;
    std::ofstream(path) << text;
    return path.string();
  }
  std::filesystem::path dir_;
};

TEST_F(SceneLoad, ReadsTheFileAndNamesTheSceneByItsStem) {
  const std::string path = write("column_collapse.toml", kMinimal);
  const Scene s = sph::load_scene(path, {});
  EXPECT_EQ(s.name, "column_collapse");
  EXPECT_EQ(s.tank.height, 0.5);
  Scene expected = parse(kMinimal);
  expected.name = "column_collapse";
  EXPECT_EQ(s, expected);
}

TEST_F(SceneLoad, AppliesOverrides) {
  const std::string path = write("dam.toml", kMinimal);
  EXPECT_EQ(sph::load_scene(path, {"material.density=2000"}).material.density, 2000.0);
}

TEST_F(SceneLoad, ErrorsStartWithThePath) {
  const std::string path = write("bad.toml", with("[material]\nfriction_angle = 95"));
  try {
    sph::load_scene(path, {});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              path + ": material.friction_angle = 95: expected a number in [0, 90) (deg)");
  }
}

TEST_F(SceneLoad, MissingFileNamesThePath) {
  const std::string path = (dir_ / "nope.toml").string();
  try {
    sph::load_scene(path, {});
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path + ": cannot read the scene file", 0), 0u) << msg;
    EXPECT_TRUE(contains(msg, "No such file")) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

TEST_F(SceneLoad, DirectoryIsNotAScene) {
  try {
    sph::load_scene(dir_.string(), {});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_TRUE(contains(e.what(), dir_.string() + ": cannot read the scene file")) << e.what();
  }
}

TEST_F(SceneLoad, ResolvedTomlLoadsBackToTheSameScene) {
  Scene s = nontrivial_scene();
  s.name = "resolved";
  const std::string path = write("resolved.toml", sph::to_toml(s));
  EXPECT_EQ(sph::load_scene(path, {}), s);
}

}  // namespace
