// The sph executable against its contract (exit codes, bad input, the run folder): it runs the real binary (SPH_BINARY) in a
// temporary folder and reads back what it prints and writes. Tiny scenes and one thread keep the
// whole file to a few seconds.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#if __has_include(<hdf5.h>)
#include <hdf5.h>
#define SPH_CLI_HDF5_SHIM 0
#else
// tests/CMakeLists.txt gives HDF5's include directories (and MPI's, which the parallel hdf5.h
// needs) to unit_tests only; integration_tests links libhdf5 through engine_io all the same.
// Until it gets them too, declare the few C API calls used here, with HDF5 1.10+ types (the
// test checks the library version before using them).
#define SPH_CLI_HDF5_SHIM 1
extern "C" {
using hid_t = std::int64_t;
using herr_t = int;
using hsize_t = unsigned long long;
herr_t H5open(void);
herr_t H5get_libversion(unsigned* major, unsigned* minor, unsigned* release);
herr_t H5Eset_auto2(hid_t estack, herr_t (*func)(hid_t, void*), void* client_data);
hid_t H5Fopen(const char* name, unsigned flags, hid_t fapl);
herr_t H5Fclose(hid_t file);
hid_t H5Dopen2(hid_t loc, const char* name, hid_t dapl);
herr_t H5Dclose(hid_t dset);
hid_t H5Dget_space(hid_t dset);
herr_t H5Sclose(hid_t space);
int H5Sget_simple_extent_ndims(hid_t space);
int H5Sget_simple_extent_dims(hid_t space, hsize_t* dims, hsize_t* maxdims);
herr_t H5Dread(hid_t dset, hid_t mem_type, hid_t mem_space, hid_t file_space, hid_t xfer, void* buf);
extern hid_t H5T_NATIVE_DOUBLE_g;
}
constexpr hid_t H5P_DEFAULT = 0, H5S_ALL = 0, H5E_DEFAULT = 0;
constexpr unsigned H5F_ACC_RDONLY = 0u;
#define H5T_NATIVE_DOUBLE (H5open(), H5T_NATIVE_DOUBLE_g)
#endif

namespace fs = std::filesystem;

namespace {

// ------------------------------------------------------------------------------------------
// Running the binary.

std::string quote(const std::string& s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// A shell command: the words quoted and joined, then `tail` (redirections) as is.
std::string command(const std::vector<std::string>& words, const std::string& tail = "") {
  std::string out;
  for (const auto& w : words) {
    if (!out.empty()) out += ' ';
    out += quote(w);
  }
  if (!tail.empty()) out += ' ';
  out += tail;
  return out;
}

// `cd DIR && timeout 120 ...`: a hang becomes a failure instead of stalling the suite.
std::string in_dir(const fs::path& dir, const std::string& cmd) {
  std::string out = "cd ";
  out += quote(dir.string());
  out += " && timeout 120 ";
  out += cmd;
  return out;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

struct Result {
  int code = -1;  // exit code; -1 when the process did not exit normally
  std::string out, err;
};

// A temporary working folder, removed at the end unless the test failed.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "-" + info->name();
    std::replace(name.begin(), name.end(), '/', '_');
    path_ = fs::temp_directory_path() / ("sph-cli-" + std::to_string(::getpid()) + "-" + name);
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    if (::testing::Test::HasFailure())
      std::fprintf(stderr, "  (kept %s)\n", path_.c_str());
    else
      fs::remove_all(path_);
  }
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& s) const { return path_ / s; }

 private:
  fs::path path_;
};

// Runs `sph ARGS...` in `dir` with stdout and stderr captured to files (stderr is then not a
// terminal). A timeout turns a hang into a failure.
Result sph(const fs::path& dir, const std::vector<std::string>& args) {
  static int serial = 0;
  const std::string tag = std::to_string(serial++);
  const fs::path out = dir / ("stdout." + tag), err = dir / ("stderr." + tag);
  std::vector<std::string> words = {SPH_BINARY};
  words.insert(words.end(), args.begin(), args.end());
  std::string redirect = ">";
  redirect += quote(out.string());
  redirect += " 2>";
  redirect += quote(err.string());
  redirect += " </dev/null";
  const std::string cmd = in_dir(dir, command(words, redirect));
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = (status != -1 && WIFEXITED(status)) ? WEXITSTATUS(status) : -1;
  r.out = read_text(out);
  r.err = read_text(err);
  return r;
}

std::string describe(const Result& r) {
  return "exit code " + std::to_string(r.code) + "\n--- stdout:\n" + r.out + "\n--- stderr:\n" + r.err;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// One line: non-empty text ending in the only newline.
::testing::AssertionResult is_one_line(const std::string& s) {
  if (s.empty()) return ::testing::AssertionFailure() << "stderr is empty";
  if (std::count(s.begin(), s.end(), '\n') != 1 || s.back() != '\n')
    return ::testing::AssertionFailure() << "stderr is not exactly one line:\n" << s;
  if (s.size() < 10) return ::testing::AssertionFailure() << "stderr is too short to explain: " << s;
  return ::testing::AssertionSuccess();
}

// ------------------------------------------------------------------------------------------
// A tiny 2D granular column: 10 x 10 particles, 250 steps to 0.05 s.

const std::string tiny_scene = R"(# tiny column for the CLI tests
[run]
dimension = 2             # [-]
end_time = 0.05           # [s]
output_interval = 0.01    # [s]
snapshot_interval = 0.02  # [s]

[resolution]
dx = 0.02                 # [m]

[material]
model = "granular"        # [-]
density = 1680.0          # [kg/m3]
friction_angle = 30.0     # [deg]

[tank]
length = 0.4              # [m]
height = 0.3              # [m]
floor = "no-slip"         # [-]
walls = "no-slip"         # [-]

[[blocks]]
min = [0.0, 0.0]          # [m]
max = [0.2, 0.2]          # [m]

[[gauges]]
name = "g1"               # inside the column: depth 0.2 m at t = 0
distance = 0.1                   # [m]
)";
constexpr double tiny_dx = 0.02, tiny_end = 0.05, tiny_output = 0.01, tiny_h = 0.2;
constexpr double tiny_rho = 1680.0, tiny_dt = 0.2 * 1.75 * tiny_dx / 35.0;  // Eq. 27, defaults

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos) throw std::logic_error("tiny_scene has no '" + from + "'");
  return text.replace(at, from.size(), to);
}

std::vector<fs::path> shipped_scenes() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(fs::path(SPH_SOURCE_DIR) / "designs" / "scenes"))
    if (e.path().extension() == ".toml") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

// The first number after `label` on a line of `sph check` output that starts with it.
std::optional<double> field(const std::string& text, const std::string& label, int which = 0) {
  std::istringstream in(text);
  std::string line;
  static const std::regex number(R"([-+]?[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?)");
  while (std::getline(in, line)) {
    if (line.rfind(label, 0) != 0) continue;
    const std::string rest = line.substr(label.size());
    auto it = std::sregex_iterator(rest.begin(), rest.end(), number);
    for (int k = 0; k < which && it != std::sregex_iterator(); ++k) ++it;
    if (it == std::sregex_iterator()) return std::nullopt;
    return std::stod(it->str());
  }
  return std::nullopt;
}

// ------------------------------------------------------------------------------------------
// HDF5 reading.

struct H5File {
  hid_t id = -1;
  explicit H5File(const fs::path& p) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // failures are reported by the test
    id = H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  }
  ~H5File() {
    if (id >= 0) H5Fclose(id);
  }
  H5File(const H5File&) = delete;
  H5File& operator=(const H5File&) = delete;
};

// Dimensions and values of a dataset; nullopt when it does not exist.
struct Dataset {
  std::vector<hsize_t> dims;
  std::vector<double> values;
};
std::optional<Dataset> read_dataset(const H5File& f, const std::string& name) {
  const hid_t d = H5Dopen2(f.id, name.c_str(), H5P_DEFAULT);
  if (d < 0) return std::nullopt;
  Dataset out;
  const hid_t space = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(space);
  out.dims.resize(std::max(rank, 0));
  H5Sget_simple_extent_dims(space, out.dims.data(), nullptr);
  H5Sclose(space);
  std::size_t n = 1;
  for (const auto k : out.dims) n *= k;
  out.values.resize(n);
  const herr_t status = H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.values.data());
  H5Dclose(d);
  if (status < 0) return std::nullopt;
  return out;
}

void expect_hdf5_usable() {
#if SPH_CLI_HDF5_SHIM
  unsigned major = 0, minor = 0, release = 0;
  H5get_libversion(&major, &minor, &release);
  ASSERT_TRUE(major > 1 || (major == 1 && minor >= 10))
      << "the HDF5 declarations in test_cli.cpp assume HDF5 >= 1.10, found " << major << "."
      << minor << "." << release;
#endif
}

// ------------------------------------------------------------------------------------------
// summary.toml reading.

double number(const toml::table& t, const std::string& dotted) {
  const toml::node_view<const toml::node> n = t.at_path(dotted);
  if (const auto d = n.value_exact<double>()) return *d;
  if (const auto i = n.value_exact<std::int64_t>()) return static_cast<double>(*i);
  ADD_FAILURE() << "summary.toml has no number " << dotted;
  return std::nan("");
}

std::int64_t integer(const toml::table& t, const std::string& dotted) {
  const auto i = t.at_path(dotted).value_exact<std::int64_t>();
  if (!i) ADD_FAILURE() << "summary.toml has no integer " << dotted;
  return i.value_or(-1);
}

std::string text(const toml::table& t, const std::string& dotted) {
  const auto s = t.at_path(dotted).value_exact<std::string>();
  if (!s) ADD_FAILURE() << "summary.toml has no string " << dotted;
  return s.value_or("");
}

}  // namespace

// ==========================================================================================
// sph check

// Every shipped scene passes and its derived quantities add up.
TEST(CliCheck, EveryShippedSceneChecks) {
  TempDir dir;
  const auto scenes = shipped_scenes();
  ASSERT_GE(scenes.size(), 8u);
  // Material particles of the validation scenes: block volume / dx^2.
  const std::map<std::string, long> expected_particles = {
      {"hydrostatic-column", 20 * 20}, {"dam-break", 40 * 80}, {"column-collapse", 40 * 20},
      {"incline", 40 * 10}};
  std::size_t found = 0;
  for (const auto& path : scenes) {
    SCOPED_TRACE(path.string());
    const Result r = sph(dir.path(), {"check", path.string()});
    ASSERT_EQ(r.code, 0) << describe(r);
    EXPECT_EQ(r.err, "");
    const toml::table scene = toml::parse_file(path.string());
    const double dx = scene.at_path("resolution.dx").value<double>().value_or(0.01);
    const double h_factor = scene.at_path("resolution.h_factor").value<double>().value_or(1.75);
    const double end_time = scene.at_path("run.end_time").value<double>().value_or(1.0);

    const auto material = field(r.out, "particles", 0), boundary = field(r.out, "particles", 1);
    ASSERT_TRUE(material && boundary) << r.out;
    EXPECT_GT(*material, 0);
    EXPECT_GT(*boundary, 0);
    EXPECT_TRUE(contains(r.out, "material") && contains(r.out, "boundary")) << r.out;
    // The flume scenes: the model auto picks ("model only what a scene needs").
    const std::map<std::string, std::string> expected_model = {
        {"flume", "2d"}, {"flume-check-dams", "2d"}, {"flume-baffles", "strip"}, {"flume-baffles-tall", "strip"},
        {"flume-baffles-quick", "strip"}};
    if (const auto it = expected_model.find(path.stem().string()); it != expected_model.end()) {
      EXPECT_TRUE(std::regex_search(r.out, std::regex("model +" + it->second + " "))) << r.out;
    }
    if (const auto it = expected_particles.find(path.stem().string()); it != expected_particles.end()) {
      ++found;
      EXPECT_EQ(*material, it->second) << r.out;
    }
    const auto printed_dx = field(r.out, "dx, h", 0), h = field(r.out, "dx, h", 1);
    ASSERT_TRUE(printed_dx && h) << r.out;
    EXPECT_NEAR(*printed_dx, dx, 1e-12);
    EXPECT_NEAR(*h, h_factor * dx, 1e-9);
    const auto dt = field(r.out, "dt");
    ASSERT_TRUE(dt) << r.out;
    EXPECT_GT(*dt, 0);
    EXPECT_LT(*dt, *h);  // Eq. 27 with any sound speed above 1 m/s
    const auto steps = field(r.out, "steps");
    ASSERT_TRUE(steps) << r.out;
    EXPECT_NEAR(*steps, std::ceil(end_time / *dt), 1.0) << r.out;
    const auto memory = field(r.out, "memory");
    ASSERT_TRUE(memory) << r.out;
    EXPECT_GE(*memory, 0);
    EXPECT_TRUE(contains(r.out, "MB")) << r.out;
    ASSERT_TRUE(field(r.out, "run time")) << r.out;
    EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(run time\s+~[0-9]+:[0-9]{2})"))) << r.out;
  }
  EXPECT_EQ(found, expected_particles.size()) << "a validation scene is missing from designs/scenes";
}

// Every key has a unit comment in the shipped scenes, and each file says where
// it comes from in a header comment.
TEST(CliCheck, ShippedScenesCommentEveryKey) {
  static const std::regex key_line(R"(^\s*[A-Za-z0-9_.-]+\s*=)");
  for (const auto& path : shipped_scenes()) {
    SCOPED_TRACE(path.string());
    std::istringstream in(read_text(path));
    std::string line;
    int keys = 0;
    ASSERT_TRUE(std::getline(in, line));
    EXPECT_EQ(line.rfind("#", 0), 0u) << "no header comment";
    while (std::getline(in, line)) {
      if (!std::regex_search(line, key_line)) continue;
      ++keys;
      EXPECT_TRUE(contains(line, "#")) << "key without a unit comment: " << line;
    }
    EXPECT_GT(keys, 10);
  }
}

// --set reaches the derived quantities.
TEST(CliCheck, SetChangesTheDerivedQuantities) {
  TempDir dir;
  const fs::path scene = fs::path(SPH_SOURCE_DIR) / "designs/scenes/hydrostatic-column.toml";
  const Result r = sph(dir.path(), {"check", scene.string(), "--set", "resolution.dx=0.02"});
  ASSERT_EQ(r.code, 0) << describe(r);
  EXPECT_EQ(field(r.out, "particles", 0).value_or(-1), 10 * 10) << r.out;
  EXPECT_NEAR(field(r.out, "dx, h", 0).value_or(-1), 0.02, 1e-12) << r.out;
}

// A slot under 3 dx across a row of baffles is named: on flume-baffles.toml at 10 mm the slot
// between each side wall and rows 1 and 3's outer baffles is 0.0233 m (2.3 dx); the rows'
// 0.0467 m between baffles, and every slot at 7 mm (3.3 dx), pass.
TEST(CliCheck, NamesASlotNarrowerThanThreeParticles) {
  TempDir dir;
  const fs::path scene = fs::path(SPH_SOURCE_DIR) / "designs/scenes/flume-baffles.toml";
  const auto slots = [](const std::string& out) {
    std::vector<std::string> found;
    std::istringstream in(out);
    for (std::string line; std::getline(in, line);)
      if (line.starts_with("slot ")) found.push_back(line);
    return found;
  };
  Result r = sph(dir.path(), {"check", scene.string()});
  ASSERT_EQ(r.code, 0) << describe(r);
  const auto found = slots(r.out);
  ASSERT_EQ(found.size(), 4u) << r.out;
  EXPECT_NE(found[0].find("row 1: 0.02333 m (2.3 dx) between the wall at y = 0 and the baffle centred at y = 0.03333 m"),
            std::string::npos) << found[0];
  EXPECT_NE(found[1].find("row 1: 0.02333 m (2.3 dx) between the baffle centred at y = 0.1667 m and the wall at y = 0.2 m"),
            std::string::npos) << found[1];
  EXPECT_NE(found[2].find("row 3: 0.02333 m"), std::string::npos) << found[2];
  r = sph(dir.path(), {"check", scene.string(), "--set", "resolution.dx=0.007"});
  ASSERT_EQ(r.code, 0) << describe(r);
  EXPECT_TRUE(slots(r.out).empty()) << r.out;
}

// ==========================================================================================
// Bad input: exit code 2, one line naming the key and the value, via the file and via --set.

struct BadCase {
  std::string name;
  std::string from, to;           // the edit of tiny_scene for the file variant
  std::vector<std::string> sets;  // the same mistake as --set overrides of tiny_scene
  std::string key;                // the key the message must name
  std::string value;              // a part of the value the message must quote
  std::string also = "";          // anything else it must say
};

void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

class CliBadInput : public ::testing::TestWithParam<BadCase> {};

TEST_P(CliBadInput, FileAndSetGiveExitTwoAndOneLine) {
  const BadCase& c = GetParam();
  TempDir dir;
  write_text(dir / "good.toml", tiny_scene);
  write_text(dir / "bad.toml", replaced(tiny_scene, c.from, c.to));
  ASSERT_EQ(sph(dir.path(), {"check", "good.toml"}).code, 0);

  std::vector<std::string> with_sets = {"check", "good.toml"};
  for (const auto& s : c.sets) with_sets.insert(with_sets.end(), {"--set", s});
  for (const auto& [how, args] : {std::pair{"file", std::vector<std::string>{"check", "bad.toml"}},
                                  std::pair{"--set", with_sets}}) {
    SCOPED_TRACE(how);
    const Result r = sph(dir.path(), args);
    EXPECT_EQ(r.code, 2) << describe(r);
    EXPECT_TRUE(is_one_line(r.err));
    EXPECT_EQ(r.out, "") << "nothing on stdout for a bad scene";
    EXPECT_TRUE(contains(r.err, c.key)) << "the message does not name " << c.key << ": " << r.err;
    EXPECT_TRUE(contains(r.err, c.value)) << "the message does not quote " << c.value << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "expected")) << r.err;
    if (!c.also.empty()) {
      EXPECT_TRUE(contains(r.err, c.also)) << r.err;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cli, CliBadInput,
    ::testing::Values(
        BadCase{"UnknownKey", "[run]\n", "[run]\nbogus_key = 1\n", {"run.bogus_key=1"},
                "run.bogus_key", "1"},
        BadCase{"WrongTypeString", "dx = 0.02", "dx = \"fine\"", {"resolution.dx=\"fine\""},
                "resolution.dx", "\"fine\""},
        BadCase{"WrongTypeBool", "end_time = 0.05", "end_time = true", {"run.end_time=true"},
                "run.end_time", "true"},
        BadCase{"DxZero", "dx = 0.02", "dx = 0.0", {"resolution.dx=0"}, "resolution.dx", "0",
                "> 0"},
        BadCase{"DxNegative", "dx = 0.02", "dx = -0.01", {"resolution.dx=-0.01"},
                "resolution.dx", "-0.01"},
        BadCase{"FrictionAngle90", "friction_angle = 30.0", "friction_angle = 90.0",
                {"material.friction_angle=90"}, "material.friction_angle", "90"},
        BadCase{"FrictionAngleMinus1", "friction_angle = 30.0", "friction_angle = -1.0",
                {"material.friction_angle=-1"}, "material.friction_angle", "-1"},
        BadCase{"BlockOutsideTank", "max = [0.2, 0.2]", "max = [0.5, 0.2]",
                {"blocks[0].max=[0.5, 0.2]"}, "blocks[0].max", "0.5"},
        BadCase{"ZeroVolumeBlock", "max = [0.2, 0.2]", "max = [0.2, 0.0]",
                {"blocks[0].max=[0.2, 0.0]"}, "blocks[0].max", "0.2"},
        BadCase{"BlockNarrowerThanTwoParticles", "dx = 0.02", "dx = 0.15", {"resolution.dx=0.15"},
                "resolution.dx", "0.15", "blocks[0]"},
        BadCase{"OverlappingBlocks", "[[gauges]]",
                "[[blocks]]\nmin = [0.1, 0.1]\nmax = [0.3, 0.25]\n\n[[gauges]]",
                {"blocks[1].min=[0.1, 0.1]", "blocks[1].max=[0.3, 0.25]"}, "blocks[1]", "0.3",
                "blocks[0]"},
        BadCase{"UnknownChoice", "floor = \"no-slip\"", "floor = \"sticky\"", {"tank.floor=sticky"},
                "tank.floor", "sticky", "no-slip"}),
    [](const ::testing::TestParamInfo<BadCase>& i) { return i.param.name; });

TEST(CliBadInputRun, RunRefusesABadSceneAndWritesNoSummary) {
  TempDir dir;
  write_text(dir / "good.toml", tiny_scene);
  const Result r = sph(dir.path(), {"run", "good.toml", "--out", "out", "--quiet", "--set",
                                    "material.friction_angle=90"});
  EXPECT_EQ(r.code, 2) << describe(r);
  EXPECT_TRUE(is_one_line(r.err));
  EXPECT_TRUE(contains(r.err, "material.friction_angle")) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out/summary.toml"));
}

TEST(CliBadInputRun, MissingSceneFile) {
  TempDir dir;
  for (const auto& args : {std::vector<std::string>{"check", "no-such-scene.toml"},
                           std::vector<std::string>{"run", "no-such-scene.toml", "--out", "out"}}) {
    SCOPED_TRACE(args[0]);
    const Result r = sph(dir.path(), args);
    EXPECT_EQ(r.code, 2) << describe(r);
    EXPECT_TRUE(is_one_line(r.err));
    EXPECT_TRUE(contains(r.err, "no-such-scene.toml")) << r.err;
    EXPECT_FALSE(fs::exists(dir / "out/summary.toml"));
  }
}

// Malformed --set arguments: exit 2, one line that quotes what was given.
TEST(CliBadInputRun, BadSetSyntax) {
  TempDir dir;
  write_text(dir / "good.toml", tiny_scene);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"nokey", "nokey"},                                   // no '='
      {"=3", "(no key)"},                                   // no key
      {"a..b=1", "a..b"},                                   // empty path segment
      {"material.friction_angle=", "material.friction_angle"},  // no value
      {"material.friction_angle=30 40", "material.friction_angle"},
      {"blocks.max=[0.2, 0.2]", "blocks.max"},             // array of tables without index
      {"run[0].end_time=1", "run[0].end_time"},             // index on a single table
      {"blocks[5].max=[0.2, 0.2]", "blocks[5].max"},        // index past the end
      {"flume.length=5", "tank"},                           // a flume table on a tank scene
  };
  for (const auto& [arg, named] : cases) {
    SCOPED_TRACE(arg);
    const Result r = sph(dir.path(), {"check", "good.toml", "--set", arg});
    EXPECT_EQ(r.code, 2) << describe(r);
    EXPECT_TRUE(is_one_line(r.err));
    EXPECT_TRUE(contains(r.err, named)) << r.err;
    EXPECT_TRUE(contains(r.err, "expected")) << r.err;
  }
  // --set without its argument is a command-line error (CLI11's message): still exit 2.
  const Result r = sph(dir.path(), {"check", "good.toml", "--set"});
  EXPECT_EQ(r.code, 2) << describe(r);
  EXPECT_TRUE(contains(r.err, "--set")) << r.err;
}

// ==========================================================================================
// A short real run and everything it writes.

TEST(CliRun, ShortColumnWritesEveryOutput) {
  ASSERT_NO_FATAL_FAILURE(expect_hdf5_usable());
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  const Result r = sph(dir.path(), {"run", "tiny.toml", "--out", "out", "--threads", "1",
                                    "--quiet", "--set", "material.friction_angle=32"});
  ASSERT_EQ(r.code, 0) << describe(r);
  EXPECT_EQ(r.err, "") << "--quiet";
  const fs::path out = dir / "out";

  // summary.toml
  ASSERT_TRUE(fs::exists(out / "summary.toml"));
  toml::table s;
  ASSERT_NO_THROW(s = toml::parse_file((out / "summary.toml").string())) << read_text(out / "summary.toml");
  const double mass = tiny_rho * 0.2 * 0.2;  // per metre of width, in 2D
  EXPECT_EQ(integer(s, "particles"), 100);
  EXPECT_GT(integer(s, "boundary_particles"), 0);
  const std::int64_t steps = integer(s, "steps");
  EXPECT_NEAR(static_cast<double>(steps), std::ceil(tiny_end / tiny_dt - 1e-9), 1.0);
  EXPECT_NEAR(number(s, "sim_time_s"), tiny_end, tiny_dt);
  EXPECT_NEAR(number(s, "sim_time_s"), steps * tiny_dt, 1e-9);
  EXPECT_GT(number(s, "wall_time_s"), 0.0);
  EXPECT_LT(number(s, "wall_time_s"), 60.0);
  EXPECT_EQ(integer(s, "ranks"), 1);
  EXPECT_EQ(integer(s, "threads"), 1);
  EXPECT_EQ(text(s, "end_reason"), "end_time");
  EXPECT_NEAR(number(s, "mass_initial_kg"), mass, 0.01 * mass);
  EXPECT_NEAR(number(s, "mass_final_kg"), number(s, "mass_initial_kg"), 1e-9 * mass);
  // The front starts at the block's edge (0.2 m) and cannot pass the far wall.
  EXPECT_GE(number(s, "front_position_m"), 0.2 - 0.5 * tiny_dx);
  EXPECT_LE(number(s, "front_position_m"), 0.4 + 0.5 * tiny_dx);
  EXPECT_EQ(text(s, "model.kind"), "2d");
  EXPECT_DOUBLE_EQ(number(s, "model.width_fraction"), 1.0);
  const double ep0 = number(s, "energy.potential_initial_j");
  EXPECT_NEAR(ep0, mass * 9.81 * 0.5 * tiny_h, 0.02 * ep0);  // m g H/2 above the floor
  EXPECT_GT(number(s, "energy.kinetic_peak_j"), 0.0);
  EXPECT_LT(number(s, "energy.kinetic_peak_j"), 0.1 * ep0);
  EXPECT_GT(number(s, "energy.dissipated_final_j"), -1e-3 * ep0);
  EXPECT_LT(number(s, "energy.dissipated_final_j"), ep0);
  EXPECT_LT(number(s, "energy.potential_final_j"), ep0);  // the column starts to slump
  EXPECT_GT(number(s, "energy.potential_final_j"), 0.9 * ep0);
  EXPECT_NEAR(number(s, "gauge.g1.max_depth_m"), tiny_h, tiny_dx);
  for (auto&& [k, v] : s)
    if (const auto d = v.value_exact<double>()) {
      EXPECT_TRUE(std::isfinite(*d)) << k.str();
    }

  // series.h5: every dataset sampled at output_interval, all of one length.
  {
    H5File f(out / "series.h5");
    ASSERT_GE(f.id, 0) << "cannot open series.h5 with HDF5";
    std::map<std::string, std::vector<double>> series;
    for (const std::string name : {"time", "front_position", "kinetic_energy", "potential_energy",
                                   "dissipated_energy", "max_speed", "gauges/g1/depth",
                                   "gauges/g1/front_velocity"}) {
      const auto d = read_dataset(f, name);
      ASSERT_TRUE(d) << "series.h5 has no dataset " << name;
      EXPECT_EQ(d->dims.size(), 1u) << name;
      series[name] = d->values;
    }
    const auto& t = series["time"];
    const std::size_t n = t.size();
    EXPECT_GE(n, 2u);
    EXPECT_EQ(n, static_cast<std::size_t>(std::lround(tiny_end / tiny_output)) + 1);
    for (const auto& [name, v] : series) {
      EXPECT_EQ(v.size(), n) << name;
      for (const double x : v) EXPECT_TRUE(std::isfinite(x)) << name;
    }
    for (std::size_t k = 0; k < n; ++k) EXPECT_NEAR(t[k], k * tiny_output, tiny_dt) << k;
    EXPECT_DOUBLE_EQ(series["kinetic_energy"].front(), 0.0);
    EXPECT_NEAR(series["potential_energy"].front(), ep0, 1e-9 * ep0);
    EXPECT_NEAR(series["potential_energy"].back(), number(s, "energy.potential_final_j"), 1e-9 * ep0);
    EXPECT_NEAR(series["dissipated_energy"].back(), number(s, "energy.dissipated_final_j"), 1e-9 * ep0);
    EXPECT_NEAR(*std::max_element(series["kinetic_energy"].begin(), series["kinetic_energy"].end()),
                number(s, "energy.kinetic_peak_j"), 1e-9 * ep0);
    EXPECT_NEAR(series["front_position"].back(), number(s, "front_position_m"), 1e-12);
    EXPECT_NEAR(series["gauges/g1/depth"].front(), tiny_h, tiny_dx);
    EXPECT_NEAR(*std::max_element(series["gauges/g1/depth"].begin(), series["gauges/g1/depth"].end()),
                number(s, "gauge.g1.max_depth_m"), 1e-12);
    EXPECT_GT(*std::max_element(series["max_speed"].begin(), series["max_speed"].end()), 0.0);
  }

  // particles.h5 + particles.xdmf: the XDMF points into the HDF5 file ParaView will read.
  {
    const std::string xdmf = read_text(out / "particles.xdmf");
    EXPECT_TRUE(contains(xdmf, "Polyvertex")) << xdmf;
    EXPECT_TRUE(contains(xdmf, "particles.h5")) << xdmf;
    const std::regex ref(R"(particles\.h5:(/[A-Za-z0-9_]+/position))");
    std::vector<std::string> positions;
    for (auto it = std::sregex_iterator(xdmf.begin(), xdmf.end(), ref); it != std::sregex_iterator(); ++it)
      positions.push_back((*it)[1].str());
    EXPECT_GE(positions.size(), 2u) << "the first and the last snapshot at least";
    H5File f(out / "particles.h5");
    ASSERT_GE(f.id, 0) << "cannot open particles.h5 with HDF5";
    for (const auto& p : positions) {
      const auto d = read_dataset(f, p);
      ASSERT_TRUE(d) << "particles.xdmf names " << p << ", which particles.h5 lacks";
      EXPECT_EQ(d->dims, (std::vector<hsize_t>{100, 3})) << p;
    }
  }

  // resolved.toml: every table, the --set value, and sph check reads it back.
  {
    toml::table resolved;
    ASSERT_NO_THROW(resolved = toml::parse_file((out / "resolved.toml").string()));
    for (const char* t : {"run", "resolution", "material", "numerics", "gravity", "tank"})
      EXPECT_TRUE(resolved[t].is_table()) << "resolved.toml has no [" << t << "]";
    ASSERT_TRUE(resolved["blocks"].is_array_of_tables()) << "resolved.toml has no [[blocks]]";
    EXPECT_EQ(resolved["blocks"].as_array()->size(), 1u);
    EXPECT_TRUE(resolved["gauges"].is_array_of_tables()) << "resolved.toml has no [[gauges]]";
    EXPECT_EQ(resolved.at_path("material.friction_angle").value<double>(), 32.0);
    EXPECT_EQ(resolved.at_path("resolution.dx").value<double>(), tiny_dx);
    EXPECT_TRUE(resolved.at_path("numerics.sound_speed").value<double>()) << "defaults are written";
    const Result again = sph(dir.path(), {"check", "out/resolved.toml"});
    ASSERT_EQ(again.code, 0) << describe(again);
    const Result original =
        sph(dir.path(), {"check", "tiny.toml", "--set", "material.friction_angle=32"});
    ASSERT_EQ(original.code, 0) << describe(original);
    // The same derived quantities, line for line after the scene name.
    auto body = [](const std::string& s) { return s.substr(s.find('\n') + 1); };
    EXPECT_EQ(body(again.out), body(original.out));
  }

  // log.txt
  EXPECT_TRUE(fs::exists(out / "log.txt"));
  EXPECT_FALSE(read_text(out / "log.txt").empty());

  // timing.csv: one row per output interval after t = 0, the stages inside the interval's wall
  // time, list entries per material particle (a 2D lattice has 36 neighbours in the kernel's
  // support, fewer at the block's edges, more with the lists' skin).
  std::istringstream timing(read_text(out / "timing.csv"));
  std::string line;
  std::getline(timing, line);
  EXPECT_EQ(line, "t_s,step,wall_s,ms_per_step,neighbours_ms,gradients_ms,walls_ms,forces_ms,update_ms,"
                  "probes_ms,list_entries_per_particle,steps_per_build,material,walls_in_reach,wall_entries_per_wall");
  std::vector<std::vector<double>> rows;
  while (std::getline(timing, line)) {
    std::vector<double> row;
    std::istringstream cells(line);
    for (std::string cell; std::getline(cells, cell, ',');) row.push_back(std::stod(cell));
    ASSERT_EQ(row.size(), 15u) << line;
    rows.push_back(row);
  }
  ASSERT_EQ(rows.size(), static_cast<std::size_t>(std::lround(tiny_end / tiny_output)));
  double wall = 0.0, staged = 0.0, last_wall = 0.0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const auto& r = rows[k];
    EXPECT_NEAR(r[0], (k + 1) * tiny_output, tiny_dt) << k;
    EXPECT_NEAR(r[1], std::round(r[0] / tiny_dt), 1.0) << k;
    EXPECT_GT(r[2], last_wall) << k;
    last_wall = r[2];
    EXPECT_GT(r[3], 0.0) << k;
    double stages = 0.0;
    for (int c = 4; c <= 9; ++c) {
      EXPECT_GE(r[c], 0.0) << k << " column " << c;
      stages += r[c];
    }
    EXPECT_LE(stages, 1.01 * r[3] + 1e-3) << "the stages of row " << k << " exceed its wall time";
    wall += r[3];
    staged += stages;
    EXPECT_GT(r[10], 12.0) << k;
    EXPECT_LT(r[10], 60.0) << k;
    EXPECT_GE(r[11], 0.0) << k;
    EXPECT_EQ(r[12], 100.0) << k;
    // the floor under a 10 x 10 block: a few layers of virtual particles in reach, each seeing
    // part of the block's bottom rows
    EXPECT_GT(r[13], 10.0) << k;
    EXPECT_LT(r[13], 200.0) << k;
    EXPECT_GT(r[14], 1.0) << k;
    EXPECT_LT(r[14], 40.0) << k;
  }
  EXPECT_GT(staged, 0.3 * wall) << "the stages should hold most of a step";
  EXPECT_NEAR(rows.back()[2], number(s, "wall_time_s"), 0.5);
}

// ==========================================================================================
// A run that blows up: exit 3, end_reason = "unstable", a message, and no metrics.

struct UnstableCase {
  std::string name;
  std::vector<std::string> sets;
};

void PrintTo(const UnstableCase& c, std::ostream* os) { *os << c.name; }

class CliUnstable : public ::testing::TestWithParam<UnstableCase> {};

TEST_P(CliUnstable, ExitsThreeAndWritesNoMetrics) {
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  std::vector<std::string> args = {"run", "tiny.toml", "--out", "out", "--threads", "1"};
  for (const auto& s : GetParam().sets) args.insert(args.end(), {"--set", s});
  const Result r = sph(dir.path(), args);
  ASSERT_EQ(r.code, 3) << describe(r);
  EXPECT_TRUE(is_one_line(r.err));
  EXPECT_FALSE(contains(r.err, "\r"));
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.err, m, std::regex(R"(particle (\d+) at step (\d+))"))) << r.err;
  EXPECT_TRUE(contains(r.err, "unstable")) << r.err;
  EXPECT_TRUE(std::regex_search(r.err, std::regex("density|NaN|wall|above the sound speed"))) << "no cause: " << r.err;

  toml::table s;
  ASSERT_NO_THROW(s = toml::parse_file((dir / "out/summary.toml").string()));
  EXPECT_EQ(text(s, "end_reason"), "unstable");
  const std::string message = text(s, "failure.message");
  EXPECT_FALSE(message.empty());
  EXPECT_TRUE(contains(r.err, message)) << "stderr and summary.toml disagree";
  EXPECT_EQ(std::stoll(m[1]), integer(s, "failure.particle"));
  EXPECT_EQ(std::stoll(m[2]), integer(s, "failure.step"));
  EXPECT_EQ(integer(s, "steps"), integer(s, "failure.step"));
  EXPECT_LT(integer(s, "steps"), std::ceil(tiny_end / tiny_dt)) << "the watchdog fired late";
  for (const char* run_key : {"particles", "boundary_particles", "sim_time_s", "wall_time_s",
                              "ranks", "threads"})
    EXPECT_TRUE(s.contains(run_key)) << run_key;
  for (const char* metric : {"mass_initial_kg", "mass_final_kg", "front_position_m", "runout_m",
                             "time_to_rest_s", "energy", "gauge", "model", "structure",
                             "flow_plane"})
    EXPECT_FALSE(s.contains(metric)) << "an unstable run reports " << metric;
}

INSTANTIATE_TEST_SUITE_P(
    Cli, CliUnstable,
    ::testing::Values(UnstableCase{"BlockThrownAtTheWall", {"blocks[0].velocity=[-200, 0]"}},
                      UnstableCase{"SoundSpeedFarTooLow",
                                   {"numerics.sound_speed=0.5", "numerics.cfl=1"}}),
    [](const ::testing::TestParamInfo<UnstableCase>& i) { return i.param.name; });

// ==========================================================================================
// Progress: only on a terminal, and never with --quiet.

TEST(CliProgress, NoProgressLineOffTerminalOrWhenQuiet) {
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  auto args = [](double end_time, const std::string& out) {
    // --overwrite: a longer attempt replaces the one before it in the same folder.
    return std::vector<std::string>{"run", "tiny.toml", "--out", out, "--threads", "1", "--overwrite",
                                    "--set", "run.end_time=" + std::to_string(end_time),
                                    "--set", "run.snapshot_interval=0"};
  };
  // On a pseudo-terminal (util-linux script), with only stderr on the terminal.
  auto on_pty = [&](std::vector<std::string> a, const std::string& log) {
    a.insert(a.begin(), SPH_BINARY);
    const std::string cmd = in_dir(
        dir.path(), command({"script", "-qec", command(a, ">/dev/null"), log}, ">/dev/null 2>&1 </dev/null"));
    const int status = std::system(cmd.c_str());
    EXPECT_TRUE(status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd;
    return read_text(dir / log);
  };
  auto wall_time = [&](const std::string& out) {
    const toml::table s = toml::parse_file((dir / out / "summary.toml").string());
    return s["wall_time_s"].value<double>().value_or(0.0);
  };

  // The runs below must outlast the half second before the first progress line, or the checks
  // are vacuous: on a terminal, lengthen the run until it shows progress.
  double end_time = 0.4;
  const bool have_pty = std::system("script -V >/dev/null 2>&1") == 0;
  if (have_pty) {
    std::string tty;
    for (int attempt = 0; attempt < 3; ++attempt) {
      tty = on_pty(args(end_time, "tty"), "tty.log");
      const double wall = wall_time("tty");
      if (wall >= 1.0) break;
      end_time *= std::clamp(1.5 / std::max(wall, 0.05), 1.5, 20.0);
    }
    EXPECT_TRUE(contains(tty, "steps/s") && contains(tty, "\r"))
        << "no progress line on a terminal after " << wall_time("tty") << " s:\n" << tty;
    std::vector<std::string> quiet = args(end_time, "tty-quiet");
    quiet.push_back("--quiet");
    const std::string tty_quiet = on_pty(quiet, "tty-quiet.log");
    EXPECT_FALSE(contains(tty_quiet, "steps/s")) << "progress despite --quiet:\n" << tty_quiet;
    EXPECT_FALSE(std::regex_search(tty_quiet, std::regex("\r[^\n]"))) << tty_quiet;
  }

  const Result plain = sph(dir.path(), args(end_time, "plain"));
  ASSERT_EQ(plain.code, 0) << describe(plain);
  EXPECT_FALSE(contains(plain.err, "\r")) << "a progress line on a non-terminal stderr";
  EXPECT_TRUE(is_one_line(plain.err)) << "only the closing line";
  if (!have_pty) GTEST_SKIP() << "no `script` for a pseudo-terminal: terminal checks skipped";
}

// ==========================================================================================
// Checkpoint and restart on the command line (the MPI suite checks that restarts match).

TEST(CliRestart, BadRestartsExitTwoAndLeaveTheRunFolder) {
  ASSERT_NO_FATAL_FAILURE(expect_hdf5_usable());
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  const Result first = sph(dir.path(), {"run", "tiny.toml", "--out", "out", "--threads", "1", "--quiet",
                                        "--set", "run.checkpoint_interval=0.02"});
  ASSERT_EQ(first.code, 0) << describe(first);
  ASSERT_TRUE(fs::exists(dir / "out/checkpoint.h5"));
  const std::string summary = read_text(dir / "out/summary.toml");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"run", "--out", "x"}, "--restart"},
      {{"run", "tiny.toml", "--restart", "out/checkpoint.h5"}, "both"},
      {{"run", "--restart", "out/none.h5"}, "out/none.h5"},
      {{"run", "--restart", "tiny.toml"}, "tiny.toml"},
      {{"run", "--restart", "out/checkpoint.h5", "--set", "material.friction_angle=20"}, "material.friction_angle"},
      {{"run", "--restart", "out/checkpoint.h5", "--set", "run.end_time=0.03"}, "run.end_time"},
  };
  for (const auto& [args, named] : cases) {
    SCOPED_TRACE(args.back());
    std::vector<std::string> a = args;
    a.push_back("--quiet");
    const Result r = sph(dir.path(), a);
    EXPECT_EQ(r.code, 2) << describe(r);
    EXPECT_TRUE(is_one_line(r.err));
    EXPECT_TRUE(contains(r.err, named)) << r.err;
    EXPECT_EQ(read_text(dir / "out/summary.toml"), summary);  // the run folder is as it was
  }
  // A longer end time continues the run past its first end; boundary.h5 and view.py are the
  // first run's (a restart writes neither).
  const std::string boundary = read_text(dir / "out/boundary.h5"), view = read_text(dir / "out/view.py");
  EXPECT_FALSE(boundary.empty() || view.empty());
  const Result longer = sph(dir.path(), {"run", "--restart", "out/checkpoint.h5", "--threads", "1", "--quiet",
                                         "--set", "run.end_time=0.07"});
  ASSERT_EQ(longer.code, 0) << describe(longer);
  const std::string text = read_text(dir / "out/summary.toml");
  EXPECT_TRUE(contains(text, "steps = " + std::to_string(std::lround(std::ceil(0.07 / tiny_dt - 1e-9)))))
      << text;
  EXPECT_TRUE(contains(text, "restarts = 1")) << text;
  EXPECT_TRUE(contains(text, "end_reason = \"end_time\"")) << text;
  EXPECT_EQ(read_text(dir / "out/boundary.h5"), boundary);
  EXPECT_EQ(read_text(dir / "out/view.py"), view);
}

// ==========================================================================================
// The command line's messages: --version, a mistyped subcommand, the closing line.

TEST(CliMessages, VersionNamesTheProjectVersion) {
  TempDir dir;
  const Result r = sph(dir.path(), {"--version"});
  EXPECT_EQ(r.code, 0) << describe(r);
  EXPECT_TRUE(std::regex_match(r.out, std::regex(R"(sph [0-9]+\.[0-9]+\.[0-9]+( \([^)]+\))?\n)"))) << r.out;
}

TEST(CliMessages, UnknownSubcommandSuggestsTheNearest) {
  TempDir dir;
  const Result r = sph(dir.path(), {"chek", "scene.toml"});
  EXPECT_EQ(r.code, 2) << describe(r);
  EXPECT_TRUE(is_one_line(r.err));
  EXPECT_TRUE(contains(r.err, "unknown subcommand 'chek' (did you mean check?)")) << r.err;
  const Result far = sph(dir.path(), {"simulate"});
  EXPECT_EQ(far.code, 2) << describe(far);
  EXPECT_TRUE(contains(far.err, "unknown subcommand 'simulate'") && !contains(far.err, "did you mean")) << far.err;
}

TEST(CliMessages, ClosingLineSaysHowTheRunEndedInWords) {
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  const Result r = sph(dir.path(), {"run", "tiny.toml", "--out", "out", "--threads", "1"});
  ASSERT_EQ(r.code, 0) << describe(r);
  const std::int64_t steps = std::lround(std::ceil(tiny_end / tiny_dt - 1e-9));
  EXPECT_TRUE(std::regex_match(r.err, std::regex("sph: finished: reached run.end_time = 0.05 s after " +
                                                 std::to_string(steps) + " steps in [0-9]+ s; summary in "
                                                 "out/summary.toml\n")))
      << r.err;
}

// ==========================================================================================
// A run folder holds one run: another one into it needs --overwrite, which removes it first.

TEST(CliOut, AnotherRunIntoAFolderNeedsOverwrite) {
  ASSERT_NO_FATAL_FAILURE(expect_hdf5_usable());
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  const Result first = sph(dir.path(), {"run", "tiny.toml", "--out", "out", "--threads", "1", "--quiet",
                                        "--set", "run.checkpoint_interval=0.02"});
  ASSERT_EQ(first.code, 0) << describe(first);
  ASSERT_TRUE(fs::exists(dir / "out/checkpoint.h5"));
  const std::string summary = read_text(dir / "out/summary.toml");
  const Result again = sph(dir.path(), {"run", "tiny.toml", "--out", "out", "--threads", "1", "--quiet"});
  EXPECT_EQ(again.code, 2) << describe(again);
  EXPECT_TRUE(is_one_line(again.err));
  EXPECT_TRUE(contains(again.err, "--out out") && contains(again.err, "summary.toml") &&
              contains(again.err, "--overwrite"))
      << again.err;
  EXPECT_EQ(read_text(dir / "out/summary.toml"), summary);
  // A restart elsewhere is a new run too.
  fs::create_directories(dir / "other");
  write_text(dir / "other/series.h5", "not a run of this checkpoint");
  const Result elsewhere = sph(dir.path(), {"run", "--restart", "out/checkpoint.h5", "--out", "other", "--quiet"});
  EXPECT_EQ(elsewhere.code, 2) << describe(elsewhere);
  EXPECT_TRUE(contains(elsewhere.err, "--out other")) << elsewhere.err;

  // --overwrite: the old run's files go first, so no stale checkpoint stays with the new run.
  const Result replaced = sph(dir.path(), {"run", "tiny.toml", "--out", "out", "--threads", "1", "--quiet",
                                           "--overwrite", "--set", "material.friction_angle=25"});
  ASSERT_EQ(replaced.code, 0) << describe(replaced);
  EXPECT_FALSE(fs::exists(dir / "out/checkpoint.h5")) << "a stale checkpoint of the replaced run";
  EXPECT_TRUE(contains(read_text(dir / "out/resolved.toml"), "friction_angle = 25")) << read_text(dir / "out/resolved.toml");
  EXPECT_NE(read_text(dir / "out/summary.toml"), summary);
  // Files that are not the run's stay.
  write_text(dir / "out/notes.txt", "mine");
  ASSERT_EQ(sph(dir.path(), {"run", "tiny.toml", "--out", "out", "--threads", "1", "--quiet", "--overwrite"}).code, 0);
  EXPECT_EQ(read_text(dir / "out/notes.txt"), "mine");
}

// ==========================================================================================
// Signals and kills on real processes: nothing of the run is lost.

// Starts `sph ARGS...` in `dir`, stdout and stderr to files, with every signal at its default
// disposition (a background job of a non-interactive shell would start with SIGINT ignored).
pid_t start_sph(const fs::path& dir, const std::vector<std::string>& args, const fs::path& err) {
  std::vector<std::string> words = {SPH_BINARY};
  words.insert(words.end(), args.begin(), args.end());
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  for (int sig : {SIGINT, SIGHUP, SIGTERM, SIGQUIT}) ::signal(sig, SIG_DFL);
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644), null = ::open("/dev/null", O_RDWR);
  if (fd < 0 || null < 0 || ::chdir(dir.c_str()) != 0) ::_exit(126);
  ::dup2(null, 0);
  ::dup2(null, 1);
  ::dup2(fd, 2);
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());
  argv.push_back(nullptr);
  ::execv(argv[0], argv.data());
  ::_exit(127);
}

// The wait status of `pid`, or nullopt (and the process killed) after `seconds`.
std::optional<int> wait_for_exit(pid_t pid, double seconds) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  int status = 0;
  while (::waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > until) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      return std::nullopt;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return status;
}

// Waits until `file` exists and holds `text` (the run has got that far); false after `seconds`.
bool wait_for_text(const fs::path& file, const std::string& text, double seconds) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (fs::exists(file) && contains(read_text(file), text)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

// The run's arguments: the tiny column for far longer than a test waits.
std::vector<std::string> long_run(const std::string& out) {
  return {"run", "tiny.toml", "--out", out, "--threads", "1", "--set", "run.end_time=100"};
}

// Every dataset of an HDF5 file with its first dimension, by `h5ls -r` (which must open it);
// empty when h5ls cannot.
std::map<std::string, long> dataset_lengths(const fs::path& file) {
  const fs::path listing = file.string() + ".ls";
  std::map<std::string, long> out;
  if (std::system(("h5ls -r " + quote(file.string()) + " >" + quote(listing.string()) + " 2>&1").c_str()) != 0)
    return out;
  std::istringstream in(read_text(listing));
  std::string line;
  std::smatch m;
  static const std::regex dataset(R"(^(\S+)\s+Dataset \{(\d+)(/Inf)?[,}])");
  while (std::getline(in, line))
    if (std::regex_search(line, m, dataset)) out[m[1]] = std::stol(m[2]);
  return out;
}

// SIGINT (Ctrl-C) and SIGHUP (a dropped terminal) stop a run as SIGTERM does: a checkpoint, a
// summary that says so, a whole series.h5 and where to continue; the process then ends by the
// signal, so that a shell sees 130 (129) and stops its script. SIGTERM keeps exit 4.
TEST(CliSignals, InterruptAndHangupStopWithACheckpoint) {
  ASSERT_NO_FATAL_FAILURE(expect_hdf5_usable());
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  for (const int sig : {SIGINT, SIGHUP, SIGTERM}) {
    SCOPED_TRACE(strsignal(sig));
    const std::string out = std::string("out-") + std::to_string(sig);
    const pid_t pid = start_sph(dir.path(), long_run(out), dir / (out + ".err"));
    // The t = 0 sample and snapshot come just before the time loop; wait for a few steps more.
    ASSERT_TRUE(wait_for_text(dir / out / "particles.xdmf", "Grid", 60)) << read_text(dir / (out + ".err"));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    ::kill(pid, sig);
    const std::optional<int> status = wait_for_exit(pid, 60);
    ASSERT_TRUE(status) << "did not stop within 60 s of the signal";
    const std::string err = read_text(dir / (out + ".err"));
    if (sig == SIGTERM) {
      EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 4) << "status " << *status << "\n" << err;
    } else {
      EXPECT_TRUE(WIFSIGNALED(*status) && WTERMSIG(*status) == sig) << "status " << *status << "\n" << err;
    }
    const std::string reason = sig == SIGTERM ? "terminated" : "interrupted";
    EXPECT_TRUE(contains(err, "sph: " + reason + ": stopped at step ") &&
                contains(err, "continue with sph run --restart " + out + "/checkpoint.h5"))
        << err;
    ASSERT_TRUE(fs::exists(dir / out / "summary.toml")) << err;
    const toml::table s = toml::parse_file((dir / out / "summary.toml").string());
    EXPECT_EQ(text(s, "end_reason"), reason);
    EXPECT_FALSE(s.contains("runout_m")) << "metrics of an unfinished run";
    EXPECT_TRUE(fs::exists(dir / out / "checkpoint.h5"));
    const std::map<std::string, long> lengths = dataset_lengths(dir / out / "series.h5");
    ASSERT_TRUE(lengths.count("/time")) << "series.h5 unreadable or without time";
    EXPECT_GE(lengths.at("/time"), 1);
  }
}

// kill -9 cannot be caught: series.h5 must hold every sample up to the last one whole.
TEST(CliSignals, KillNineLeavesAReadableSeries) {
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  for (int attempt = 0; attempt < 3; ++attempt) {
    SCOPED_TRACE(attempt);
    const std::string out = "out-" + std::to_string(attempt);
    const pid_t pid = start_sph(dir.path(), long_run(out), dir / (out + ".err"));
    // The second snapshot (t = 0.02 s) comes after the samples at 0.01 and 0.02 s.
    ASSERT_TRUE(wait_for_text(dir / out / "particles.xdmf", "step_000000000", 60));
    const std::string first = read_text(dir / out / "particles.xdmf");
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (read_text(dir / out / "particles.xdmf") == first && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::this_thread::sleep_for(std::chrono::milliseconds(37 * attempt));  // anywhere between samples
    ::kill(pid, SIGKILL);
    ASSERT_TRUE(wait_for_exit(pid, 30));
    const std::map<std::string, long> lengths = dataset_lengths(dir / out / "series.h5");
    ASSERT_TRUE(lengths.count("/time")) << "series.h5 unreadable after kill -9:\n"
                                        << read_text(dir / out / "series.h5.ls");
    EXPECT_GE(lengths.at("/time"), 2);
    for (const auto& [name, n] : lengths) EXPECT_EQ(n, lengths.at("/time")) << name;
  }
}

// Off a terminal (nohup, a log file, Slurm) a progress line every 10 s on stderr, and always
// one into log.txt, also with --quiet (which silences stderr).
TEST(CliProgress, OffTerminalALineEveryTenSecondsAndInTheLog) {
  TempDir dir;
  write_text(dir / "tiny.toml", tiny_scene);
  for (const bool quiet : {false, true}) {
    SCOPED_TRACE(quiet ? "--quiet" : "plain");
    const std::string out = quiet ? "quiet" : "plain";
    std::vector<std::string> args = long_run(out);
    if (quiet) args.push_back("--quiet");
    const pid_t pid = start_sph(dir.path(), args, dir / (out + ".err"));
    const bool logged = wait_for_text(dir / out / "log.txt", "progress: t = ", 60);
    ::kill(pid, SIGTERM);
    ASSERT_TRUE(wait_for_exit(pid, 60));
    ASSERT_TRUE(logged) << read_text(dir / out / "log.txt");
    const std::string err = read_text(dir / (out + ".err"));
    EXPECT_FALSE(contains(err, "\r")) << err;
    EXPECT_EQ(std::regex_search(err, std::regex(R"(sph: t = [0-9.]+ / 100\.000 s   step [0-9]+   [0-9]+ steps/s   ETA )")),
              !quiet)
        << err;
  }
}
