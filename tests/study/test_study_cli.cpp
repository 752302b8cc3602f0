// The study binary against real sph runs of tiny column-collapse scenes (Δx = 20 mm, 50
// particles, a fraction of a second each): resume, --force, a failing case, a timeout,
// Ctrl-C, two concurrent processes on one database, query formats, report bytes, bad input.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>

#include "store.hpp"

namespace fs = std::filesystem;

namespace {

struct Result {
  int code;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class StudyCli : public ::testing::Test {
 protected:
  fs::path dir;
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir = fs::path(STUDY_TEST_DIR) / info->name();
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  fs::path db() const { return dir / "results" / "results.db"; }

  // A design on the shipped column collapse; `body` adds [sweep], [zip], [run] ...
  fs::path design(const std::string& name, const std::string& body) const {
    const fs::path p = dir / (name + ".toml");
    std::ofstream(p) << fmt("[study]\nname = \"" + name + "\"\nscene = \"" SPH_SOURCE_DIR "/designs/scenes/column-collapse.toml\"\n"
                            "[set]\n\"resolution.dx\" = 0.02\n\"run.snapshot_interval\" = 0.0\n" + body);
    return p;
  }
  static std::string fmt(const std::string& s) { return s; }

  Result study(const std::string& args) const {
    const std::string cmd = "cd '" + dir.string() + "' && '" STUDY_BINARY "' " + args + " > out.txt 2> err.txt";
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(dir / "out.txt"), slurp(dir / "err.txt")};
  }
  study::Table sql(const std::string& q) const {
    study::Store s(db().string());
    return s.query(q);
  }
  std::int64_t count(const std::string& q) const { return sql(q).rows.at(0).at(0).i; }
};

const char* three = "[sweep]\n\"material.friction_angle\" = [26.0, 30.0, 34.0]\n\"run.end_time\" = [0.2]\n";

}  // namespace

TEST_F(StudyCli, RunsResumesAndForces) {
  const auto d = design("three", three);
  const Result r = study("run three.toml --db results/results.db --jobs 2");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 3);
  EXPECT_EQ(count("SELECT COUNT(*) FROM metrics WHERE key = 'front_position_m' AND unit = 'm'"), 3);
  // every summary key is stored
  const auto id = sql("SELECT case_id, out_dir FROM runs LIMIT 1").rows.at(0);
  const std::string summary = slurp(fs::path(id[1].s) / "summary.toml");
  std::size_t lines = 0;
  for (char c : summary) lines += c == '\n';
  EXPECT_EQ(count("SELECT COUNT(*) FROM metrics WHERE run_id = 1"), static_cast<std::int64_t>(lines));
  for (const char* f : {"scene.toml", "stdout.txt", "stderr.txt", "resolved.toml", "series.h5"})
    EXPECT_TRUE(fs::exists(fs::path(id[1].s) / f)) << f;
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE engine_version <> '' AND host <> '' AND started_at LIKE '20%' "
                  "AND ranks = 1 AND wall_time_s > 0 AND particles = 50 AND resolved_scene LIKE '%friction_angle%'"), 3);
  EXPECT_EQ(count("SELECT COUNT(*) FROM v_three WHERE status = 'done' AND material_friction_angle IN (26, 30, 34) "
                  "AND front_position_m > 0"), 3);
  // a rerun skips, --force reruns
  ASSERT_EQ(study("run three.toml --db results/results.db").code, 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 3);
  ASSERT_EQ(study("run three.toml --db results/results.db --force -j 2").code, 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 6);
  EXPECT_EQ(count("SELECT COUNT(*) FROM v_three"), 3);
  // status, and the bare-name lookup in designs/
  const Result s = study("status --db results/results.db three");
  EXPECT_NE(s.out.find("three  3      3     0"), std::string::npos) << s.out;
}

TEST_F(StudyCli, AFailingCaseIsRecordedAndTheOthersFinish) {
  // c = 1 m/s is far below 10 sqrt(gH): the engine's watchdog stops that run (exit 3).
  design("fails", "[sweep]\n\"numerics.sound_speed\" = [35.0, 1.0, 30.0]\n\"run.end_time\" = [0.2]\n");
  const Result r = study("run fails.toml --db results/results.db -j 1");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("failed (unstable, exit 3)"), std::string::npos) << r.err;
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 2);
  const auto failed = sql("SELECT exit_code, end_reason, stderr_tail FROM runs WHERE status = 'failed'");
  ASSERT_EQ(failed.rows.size(), 1u);
  EXPECT_EQ(failed.rows[0][0].i, 3);
  EXPECT_EQ(failed.rows[0][1].s, "unstable");
  EXPECT_NE(failed.rows[0][2].s.find("unstable run"), std::string::npos) << failed.rows[0][2].s;
  // failed cases are not retried unless asked
  study("run fails.toml --db results/results.db");
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 3);
  study("run fails.toml --db results/results.db --retry-failed");
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'failed'"), 2);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 4);
}

TEST_F(StudyCli, ATimeoutIsAFailure) {
  design("slow", "[sweep]\n\"run.end_time\" = [0.1, 60.0]\n\"run.stop_at_rest\" = [false]\n[run]\ntimeout = 8\n");
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(study("run slow.toml --db results/results.db -j 2").code, 1);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 30.0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 1);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'failed' AND end_reason = 'timeout'"), 1);
}

TEST_F(StudyCli, CtrlCStopsCleanly) {
  design("stop", "[sweep]\n\"run.end_time\" = [0.1, 30.0, 0.2]\n\"run.stop_at_rest\" = [false]\n");
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open((dir / "err.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 2);
    if (chdir(dir.c_str()) != 0) _exit(126);
    execl(STUDY_BINARY, STUDY_BINARY, "run", "stop.toml", "--db", "results/results.db", "-j", "1", nullptr);
    _exit(127);
  }
  // wait until the long case runs, then interrupt
  for (int i = 0; i < 200; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (fs::exists(db()) && count("SELECT COUNT(*) FROM runs WHERE status = 'done'") == 1 &&
        count("SELECT COUNT(*) FROM runs WHERE status = 'running'") == 1)
      break;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_EQ(WEXITSTATUS(status), 130) << slurp(dir / "err.txt");
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 1);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'interrupted'"), 1);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'running'"), 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 2);  // the third never started
}

TEST_F(StudyCli, TwoProcessesOnOneDatabase) {
  design("pair", "[sweep]\n\"material.friction_angle\" = [26.0, 28.0, 30.0, 32.0]\n\"run.end_time\" = [0.2, 0.3]\n");
  const std::string cmd = "cd '" + dir.string() + "' && '" STUDY_BINARY "' run pair.toml --db results/results.db -j 1";
  // create the database first so that both processes race on the cases, not on the schema
  ASSERT_EQ(study("run pair.toml --db results/results.db --dry-run").code, 0);
  const int a = std::system((cmd + " > a.txt 2>&1 &").c_str());
  const int b = std::system((cmd + " > b.txt 2>&1; wait").c_str());
  ASSERT_EQ(a, 0);
  ASSERT_EQ(b, 0);
  for (int i = 0; i < 300 && count("SELECT COUNT(*) FROM runs WHERE status = 'done'") < 8; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 8);
  EXPECT_EQ(count("SELECT COUNT(DISTINCT case_id) FROM runs WHERE status = 'done'"), 8);
  EXPECT_EQ(count("SELECT COUNT(DISTINCT pid) FROM runs"), 2) << "both processes ran cases";
  EXPECT_EQ(sql("PRAGMA integrity_check").rows.at(0).at(0).s, "ok");
}

TEST_F(StudyCli, QueryFormats) {
  design("q", "[sweep]\n\"material.friction_angle\" = [26.0, 30.0]\n\"run.end_time\" = [0.2]\n");
  ASSERT_EQ(study("run q.toml --db results/results.db").code, 0);
  const std::string q = "query --db results/results.db \"select material_friction_angle as phi, status from v_q order by phi\"";
  EXPECT_EQ(study(q).out, "phi  status\n---  ------\n26   done\n30   done\n");
  EXPECT_EQ(study(q + " --format csv").out, "phi,status\n26,done\n30,done\n");
  EXPECT_EQ(study(q + " --format json").out, "[\n {\"phi\": 26, \"status\": \"done\"},\n {\"phi\": 30, \"status\": \"done\"}\n]\n");
  const Result bad = study("query --db results/results.db \"select x from nowhere\"");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("no such table: nowhere"), std::string::npos);
}

TEST_F(StudyCli, ReportBytesAreStable) {
  design("rep", "[sweep]\n\"resolution.dx\" = [0.04, 0.02, 0.01]\n\"run.end_time\" = [0.2]\n");
  // [set] fixes dx already; a design that sweeps it must not also set it
  Result r = study("run rep.toml --db results/results.db -j 2");
  ASSERT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("set.\"resolution.dx\" = 0.02: expected a key that is not also swept"), std::string::npos) << r.err;
  std::ofstream(dir / "rep.toml") << "[study]\nname = \"rep\"\nscene = \"" SPH_SOURCE_DIR "/designs/scenes/column-collapse.toml\"\n"
                                     "[set]\n\"run.end_time\" = 0.2\n\"run.snapshot_interval\" = 0.0\n"
                                     "[sweep]\n\"resolution.dx\" = [0.04, 0.02, 0.01]\n";
  ASSERT_EQ(study("run rep.toml --db results/results.db -j 2").code, 0);
  ASSERT_EQ(study("report rep.toml --db results/results.db --out reports").code, 0);
  std::map<std::string, std::string> first;
  for (const auto& e : fs::recursive_directory_iterator(dir / "reports"))
    if (e.is_regular_file()) first[e.path().lexically_relative(dir).string()] = slurp(e.path());
  EXPECT_TRUE(first.count("reports/rep.md") && first.count("reports/rep.csv") && first.count("reports/plots/rep-trend.png") &&
              first.count("reports/plots/rep-error.png"));
  fs::remove_all(dir / "reports");
  ASSERT_EQ(study("report rep --db results/results.db --out reports").code, 0);  // by study name
  std::map<std::string, std::string> second;
  for (const auto& e : fs::recursive_directory_iterator(dir / "reports"))
    if (e.is_regular_file()) second[e.path().lexically_relative(dir).string()] = slurp(e.path());
  EXPECT_EQ(first.size(), second.size());
  for (const auto& [k, v] : first) EXPECT_TRUE(second[k] == v) << k << " differs";
  const std::string md = first["reports/rep.md"];
  EXPECT_NE(md.find("## Convergence in Δx"), std::string::npos);
  EXPECT_NE(md.find("| `front_position_m` |"), std::string::npos) << md;
  EXPECT_NE(md.find("particle-steps"), std::string::npos);
}

TEST_F(StudyCli, BadInputExitsTwoNamingTheKey) {
  design("bad", "[sweep]\n\"material.friction_anlge\" = [26.0]\n");
  Result r = study("run bad.toml --db results/results.db");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("sweep.\"material.friction_anlge\" = [26.0]: expected a key of the scene"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1);
  design("range", "[sweep]\n\"material.friction_angle\" = [26.0, 95.0]\n");
  r = study("run range.toml --db results/results.db");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("material.friction_angle = 95.0: expected"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(db()));
  // Van Dine on a flume with one dam: the rule is named even before sph has flumes
  std::ofstream(dir / "flume.toml") << "[flume]\nslope = 26.0\nwidth = 0.2\n[[check_dams]]\ndistance = 0.8\nheight = 0.12\n";
  std::ofstream(dir / "dams.toml") << "[study]\nname = \"dams\"\nscene = \"flume.toml\"\n"
                                      "[rules]\ncheck_dam_spacing = { rule = \"van-dine\", n = 0.75 }\n";
  r = study("run dams.toml --db results/results.db");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("rules.check_dam_spacing = {n = 0.75, rule = \"van-dine\"}: expected a scene with at least 2 [[check_dams]] to space (it has 1)"),
            std::string::npos) << r.err;
  design("cores", "");
  r = study("run cores.toml --db results/results.db --jobs 64 --ranks 2");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--jobs x --ranks = 64 x 2 = 128: expected at most the"), std::string::npos) << r.err;
}

TEST_F(StudyCli, DryRunShowsTheEnginesChoice) {
  design("dry", three);
  const Result r = study("run dry.toml --db results/results.db --dry-run");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("3 cases"), std::string::npos);
  EXPECT_NE(r.out.find("2d (2D)  50 material, 232 boundary"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(db()));
}
