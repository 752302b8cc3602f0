// The study binary against real sph runs of tiny column-collapse scenes (Δx = 20 mm, 50
// particles, a fraction of a second each): resume, --force, a failing case, a timeout,
// Ctrl-C, two concurrent processes on one database, query formats, report bytes, bad input;
// every shipped design dry-runs; a tiny flume study's report (pressure profile, plots); a tiny
// baffle study's pictures of the flow; several scenes.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <thread>
#include <set>
#include <vector>

#include <fmt/format.h>
#include <zlib.h>

#include "engine_lock.hpp"
#include "series.hpp"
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

  Result study(const std::string& args) const { return study_in(dir, args); }
  Result study_in(const fs::path& cwd, const std::string& args) const {
    const std::string cmd = "cd '" + cwd.string() + "' && '" STUDY_BINARY "' " + args + " > '" + (dir / "out.txt").string() +
                            "' 2> '" + (dir / "err.txt").string() + "'";
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(dir / "out.txt"), slurp(dir / "err.txt")};
  }
  study::Table sql(const std::string& q) const {
    study::Store s(db().string());
    return s.query(q);
  }
  std::int64_t count(const std::string& q) const { return sql(q).rows.at(0).at(0).i; }
  // `study run DESIGN -j JOBS ARGS...` in the background, in its own process group (as a shell
  // starts a job), stdin from /dev/null and stderr to err.txt: not a terminal.
  pid_t start_study(const char* design, int jobs = 1, const std::vector<std::string>& args = {}) const {
    const std::string j = std::to_string(jobs);
    const pid_t pid = fork();
    if (pid == 0) {
      setpgid(0, 0);
      const int fd = ::open((dir / "err.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int in = ::open("/dev/null", O_RDONLY);
      dup2(fd, 2);
      dup2(in, 0);
      if (chdir(dir.c_str()) != 0) _exit(126);
      std::vector<const char*> argv{STUDY_BINARY, "run", design, "--db", "results/results.db", "-j", j.c_str()};
      for (const auto& a : args) argv.push_back(a.c_str());
      argv.push_back(nullptr);
      execv(STUDY_BINARY, const_cast<char* const*>(argv.data()));
      _exit(127);
    }
    setpgid(pid, pid);
    return pid;
  }
  // Waits (up to `seconds`) until `q` counts `n`.
  bool wait_for(const std::string& q, std::int64_t n, double seconds) const {
    for (int i = 0; i < seconds * 10; ++i) {
      // once the study has made the database (WAL mode: its -wal file exists)
      if (fs::exists(db().string() + "-wal") && count(q) == n) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  }
  // Starts `design` (4 cases, the middle two long), waits until the two long ones run, and
  // kills the study's whole process group with SIGKILL, as a dropped session or the OOM
  // killer would. Returns the case folders of the two that were running.
  std::vector<fs::path> kill_nine_mid_study(const char* design, const std::vector<std::string>& args = {}) const {
    const pid_t pid = start_study(design, 2, args);
    EXPECT_TRUE(wait_for("SELECT COUNT(*) FROM runs WHERE status = 'running'", 2, 120) &&
                wait_for("SELECT COUNT(*) FROM runs WHERE status = 'done'", 1, 60))
        << slurp(dir / "err.txt");
    std::vector<fs::path> running;
    for (const auto& row : sql("SELECT out_dir FROM runs WHERE status = 'running'").rows) running.push_back(row[0].s);
    // and until both engines step (sph logs its decomposition then): a SIGTERM then gives a checkpoint
    for (int i = 0; i < 600; ++i) {
      if (std::all_of(running.begin(), running.end(), [](const fs::path& d) {
            return slurp(d / "log.txt").find("decomposition:") != std::string::npos;
          }))
        break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    kill(-pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
    return running;
  }
  // Waits (up to `seconds`) until no engine holds any of these folders' locks.
  static bool folders_free(const std::vector<fs::path>& dirs, double seconds) {
    for (int i = 0; i < seconds * 10; ++i) {
      if (std::none_of(dirs.begin(), dirs.end(), [](const fs::path& d) { return study::lock_holder(d).has_value(); }))
        return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  }
  // Ctrl-C to that process after `ms` milliseconds; its exit status.
  static int interrupt(pid_t pid, int ms) {
    std::this_thread::sleep_for(std::chrono::milliseconds(ms));
    kill(pid, SIGINT);
    int status = 0;
    waitpid(pid, &status, 0);
    return WEXITSTATUS(status);
  }
};

// Four cases, the middle two long (several seconds), for a study killed while they run.
// The two long cases must outlast a kill -9 of their study and its rerun: 4 s of flow took 2 s
// on an idle Zen 5 and finished before the rerun's SIGTERM, so they run 16 s.
const char* two_long = "[sweep]\n\"run.end_time\" = [0.1, 16.0, 16.1, 0.2]\n\"run.stop_at_rest\" = [false]\n";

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
  const pid_t pid = start_study("stop.toml");
  // wait until the long case runs, then interrupt
  for (int i = 0; i < 200; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (fs::exists(db()) && count("SELECT COUNT(*) FROM runs WHERE status = 'done'") == 1 &&
        count("SELECT COUNT(*) FROM runs WHERE status = 'running'") == 1)
      break;
  }
  EXPECT_EQ(interrupt(pid, 500), 130) << slurp(dir / "err.txt");
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 1);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'interrupted'"), 1);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'running'"), 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 2);  // the third never started
}

// Ctrl-C stops sph with SIGTERM, which writes its checkpoint; the next `study run` goes on from
// it, and ends where a run from t = 0 ends (restarts are exact on one rank).
TEST_F(StudyCli, AStoppedCaseGoesOnFromItsCheckpoint) {
  design("resume", "[sweep]\n\"run.end_time\" = [8.0]\n\"run.stop_at_rest\" = [false]\n");
  const pid_t pid = start_study("resume.toml");
  for (int i = 0; i < 300; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (fs::exists(db()) && count("SELECT COUNT(*) FROM runs WHERE status = 'running'") == 1) break;
  }
  ASSERT_EQ(interrupt(pid, 1500), 130) << slurp(dir / "err.txt");
  ASSERT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'interrupted'"), 1);
  const fs::path out = sql("SELECT out_dir FROM runs").rows.at(0).at(0).s;
  ASSERT_TRUE(fs::exists(out / "checkpoint.h5"));

  const Result r = study("run resume.toml --db results/results.db");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 1);
  const std::string log = slurp(out / "log.txt");
  EXPECT_NE(log.find("restarted from the checkpoint of step"), std::string::npos) << log;
  const auto metric = [&](const std::string& key) {
    return sql("SELECT m.value FROM metrics m JOIN runs r ON r.id = m.run_id WHERE r.status = 'done' AND m.key = '" +
               key + "' ORDER BY r.id DESC LIMIT 1").rows.at(0).at(0).number().value();
  };
  EXPECT_EQ(metric("restarts"), 1.0);
  EXPECT_NEAR(metric("sim_time_s"), 8.0, 1e-9);
  const double front = metric("front_position_m"), dissipated = metric("energy.dissipated_final_j");
  // The case cost the engine's wall time over both launches (the first ran 1.5 s), and the
  // report says so, not the second launch's alone.
  const double total = metric("wall_time_s");
  const double last = sql("SELECT wall_time_s FROM runs WHERE status = 'done'").rows.at(0).at(0).number().value();
  EXPECT_GT(total, last + 0.5);
  ASSERT_EQ(study("report resume.toml --db results/results.db --out reports").code, 0);
  char cell[64];
  std::snprintf(cell, sizeof cell, " | %.4g | ", total);
  EXPECT_NE(slurp(dir / "reports/resume.md").find(cell), std::string::npos) << cell << slurp(dir / "reports/resume.md");

  // --force starts afresh (the checkpoint is dropped) and ends at the same state.
  ASSERT_EQ(study("run resume.toml --db results/results.db --force").code, 0);
  EXPECT_EQ(metric("restarts"), 0.0);
  EXPECT_NEAR(metric("front_position_m"), front, 1e-12 * std::abs(front));
  EXPECT_NEAR(metric("energy.dissipated_final_j"), dissipated, 1e-10 * std::abs(dissipated));
}

// kill -9 of a running study's process group leaves its engines running (they live in their
// own groups). The immediate rerun starts no second engine in their folders: it waits for them
// and records their runs. Every case ends done, each ran once, nothing is recorded failed.
TEST_F(StudyCli, AfterKillNineTheRerunWaitsForTheEnginesAndRecordsThem) {
  design("orphans", two_long);
  const auto running = kill_nine_mid_study("orphans.toml");
  ASSERT_EQ(running.size(), 2u);
  for (const auto& d : running) {
    const auto h = study::lock_holder(d);
    EXPECT_TRUE(h.has_value()) << d << ": the engine outlives its study and holds the folder";
    if (!h) continue;
    EXPECT_EQ(h->host, study::host_name());
    EXPECT_GT(h->pid, 0);
    EXPECT_FALSE(h->started.empty());
  }
  const Result r = study("run orphans.toml --db results/results.db -j 2");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("outlived its study; waiting for it"), std::string::npos) << r.err;
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 4) << "each case ran once";
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 4);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status <> 'done'"), 0);
  EXPECT_EQ(sql("PRAGMA integrity_check").rows.at(0).at(0).s, "ok");
  for (const auto& d : running) {
    EXPECT_FALSE(study::lock_holder(d).has_value()) << d;
    EXPECT_EQ(slurp(d / "log.txt").find("restarted"), std::string::npos) << d;
    EXPECT_EQ(slurp(d / "stderr.txt").find("unable to lock"), std::string::npos) << d;
  }
}

// An engine whose study died finishes its case with no study at all; the next `study run`
// records its run as done and runs only what was never started.
TEST_F(StudyCli, AnEngineThatOutlivesItsStudyIsRecordedByTheNextRun) {
  design("late", two_long);
  const auto running = kill_nine_mid_study("late.toml");
  ASSERT_EQ(running.size(), 2u);
  ASSERT_TRUE(folders_free(running, 120));
  for (const auto& d : running) {
    const auto e = study::engine_done(d);
    ASSERT_TRUE(e.has_value()) << d;
    EXPECT_EQ(e->exit_code, 0);
    EXPECT_EQ(e->how, "exited");
    EXPECT_TRUE(fs::exists(d / "summary.toml"));
  }
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'running'"), 2);  // as the dead study left them
  const Result r = study("run late.toml --db results/results.db -j 2");
  EXPECT_EQ(r.code, 0) << r.err;
  std::size_t recorded = 0;
  for (std::size_t at = 0; (at = r.err.find("recorded the run its engine ended after its study died (done)", at)) != std::string::npos; ++at)
    ++recorded;
  EXPECT_EQ(recorded, 2u) << r.err;
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 4);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done' AND wall_time_s > 0 AND particles = 50"), 4);
  EXPECT_EQ(count("SELECT COUNT(*) FROM v_late WHERE status = 'done' AND front_position_m > 0"), 4);
  EXPECT_EQ(sql("PRAGMA integrity_check").rows.at(0).at(0).s, "ok");
}

// --kill-stale stops the engines of a dead study (SIGTERM: each writes its checkpoint), and the
// rerun goes on from their checkpoints.
TEST_F(StudyCli, KillStaleStopsTheDeadStudysEnginesAndGoesOnFromTheirCheckpoints) {
  design("stale", two_long);
  const auto running = kill_nine_mid_study("stale.toml");
  ASSERT_EQ(running.size(), 2u);
  const Result r = study("run stale.toml --db results/results.db -j 2 --kill-stale");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("stopping 2 engines whose study died (--kill-stale)"), std::string::npos) << r.err;
  EXPECT_EQ(count("SELECT COUNT(DISTINCT case_id) FROM runs WHERE status = 'done'"), 4);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'interrupted'"), 2);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'failed'"), 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM metrics m JOIN runs r ON r.id = m.run_id WHERE r.status = 'done' AND "
                  "m.key = 'restarts' AND m.value = 1"), 2);
  EXPECT_EQ(sql("PRAGMA integrity_check").rows.at(0).at(0).s, "ok");
}

// --engines-die-with-study: the engines of a study killed with -9 get SIGTERM from their
// supervisors, write their checkpoints and exit; the rerun goes on from them.
TEST_F(StudyCli, EnginesDieWithTheirStudyWhenAsked) {
  design("tied", two_long);
  const auto running = kill_nine_mid_study("tied.toml", {"--engines-die-with-study"});
  ASSERT_EQ(running.size(), 2u);
  ASSERT_TRUE(folders_free(running, 30)) << "the engines stopped";
  for (const auto& d : running) {
    const auto e = study::engine_done(d);
    ASSERT_TRUE(e.has_value()) << d;
    EXPECT_EQ(e->how, "study-died");
    EXPECT_NE(slurp(d / "log.txt").find("terminated: stopped at step"), std::string::npos) << d << ": sph got SIGTERM";
    EXPECT_TRUE(fs::exists(d / "checkpoint.h5")) << d;
  }
  const Result r = study("run tied.toml --db results/results.db -j 2");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(count("SELECT COUNT(DISTINCT case_id) FROM runs WHERE status = 'done'"), 4);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'interrupted'"), 2);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'failed'"), 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM metrics m JOIN runs r ON r.id = m.run_id WHERE r.status = 'done' AND "
                  "m.key = 'restarts' AND m.value = 1"), 2);
}

TEST_F(StudyCli, TwoProcessesOnOneDatabase) {
  design("pair", "[sweep]\n\"material.friction_angle\" = [26.0, 28.0, 30.0, 32.0]\n\"run.end_time\" = [0.2, 0.3]\n");
  const std::string cmd = "cd '" + dir.string() + "' && '" STUDY_BINARY "' run pair.toml --db results/results.db -j 1";
  // create the database first so that both processes race on the cases, not on the schema
  ASSERT_EQ(study("run pair.toml --db results/results.db --dry-run").code, 0);
  const int a = std::system((cmd + " > a.txt 2>&1 &").c_str());
  // b starts once a has claimed its first case: started together on a loaded machine, a could
  // start so late that b ran all eight.
  for (int i = 0; i < 300 && count("SELECT COUNT(*) FROM runs") < 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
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
              first.count("reports/plots/rep-error.png") && first.count("reports/plots/rep-cost.png"));
  // the cost plot has one line per case, from its timing.csv
  EXPECT_EQ(std::count(first["reports/plots/rep-cost.dat"].begin(), first["reports/plots/rep-cost.dat"].end(), '#'), 3);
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
  EXPECT_NE(md.find("| order p | asymptotic | extrapolated | GCI (finest) |"), std::string::npos) << md;
  EXPECT_NE(md.find("| wall time (s) |"), std::string::npos) << md;
  // the front at a quarter, half and three quarters of the 0.2 s every run lasted
  for (const char* k : {"| `front_at_0.05s_m` |", "| `front_at_0.1s_m` |", "| `front_at_0.15s_m` |"})
    EXPECT_NE(md.find(k), std::string::npos) << k;
  EXPECT_NE(md.find("One more refinement by the same ratio (2) to Δx = 0.005 would take about"), std::string::npos) << md;
  EXPECT_NE(md.find("M particle-steps/s). "), std::string::npos) << md;
  EXPECT_NE(md.find("particle-steps"), std::string::npos);
  // the error plot draws design values (not the first metric in alphabetical order, an energy)
  std::istringstream dat(first["reports/plots/rep-error.dat"]);
  int drawn = 0;
  for (std::string line; std::getline(dat, line);)
    if (line.starts_with("# ")) {
      const std::string key = line.substr(line.find('(') + 1, line.find(')') - line.find('(') - 1);
      ++drawn;
      EXPECT_TRUE(key == "front_position_m" || key == "runout_m" || key == "time_to_rest_s" || key.starts_with("gauge.") ||
                  key.starts_with("structure.") || key.starts_with("flow_plane."))
          << line;
    }
  EXPECT_GT(drawn, 0) << first["reports/plots/rep-error.dat"];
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
  // Van Dine on a flume with one dam: the rule is named before the engine reads the scene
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
  EXPECT_NE(r.out.find("model    material  boundary  time"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2d (2D)  50        232"), std::string::npos) << r.out;
  // The estimate runs to end_time; the collapse stops at rest, so it is an upper bound.
  EXPECT_NE(r.out.find("less if the flow comes to rest first"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("an upper bound: 3 of the 3 cases stop when the flow comes to rest"), std::string::npos)
      << r.out;
  design("dry2", std::string(three) + "\"run.stop_at_rest\" = [false]\n");
  const Result to_end = study("run dry2.toml --db results/results.db --dry-run");
  ASSERT_EQ(to_end.code, 0) << to_end.err;
  EXPECT_EQ(to_end.out.find("comes to rest"), std::string::npos) << to_end.out;
  EXPECT_FALSE(fs::exists(db()));
}

namespace {

// A tiny 2D flume (plane strain: check dams span the width): 0.001 m3 of sand, a 0.6 m flume,
// one check dam at 0.15 m (the front reaches 0.26 m by 0.4 s), two flow planes; dx = 5 mm,
// 0.4 s. A few seconds per run.
const char* tiny_flume = R"(
[run]
dimension = 3
end_time = 0.4
output_interval = 0.01
snapshot_interval = 0.0
stop_at_rest = false
[resolution]
dx = 0.005
[flume]
slope = 26.0
length = 0.6
width = 0.2
runout_length = 0.2
[container]
length = 0.15
volume = 0.001
height = 0.15
[[check_dams]]
distance = 0.15
height = 0.03
thickness = 0.02
[[gauges]]
name = "g1"
distance = 0.12
[[flow_planes]]
name = "p1"
distance = 0.17
[[flow_planes]]
name = "p2"
distance = 0.4
)";

// The cell of `md`'s table row that starts with `row_start`, column `col` (0-based).
std::string cell(const std::string& md, const std::string& row_start, std::size_t col) {
  const auto at = md.find("\n" + row_start);
  if (at == std::string::npos) return "";
  const std::string line = md.substr(at + 1, md.find('\n', at + 1) - at - 1);
  std::vector<std::string> cells;
  std::size_t p = 1;
  while (p < line.size()) {
    const auto q = line.find('|', p);
    if (q == std::string::npos) break;
    std::string c = line.substr(p, q - p);
    c.erase(0, c.find_first_not_of(' '));
    c.erase(c.find_last_not_of(' ') + 1);
    cells.push_back(c);
    p = q + 1;
  }
  return col < cells.size() ? cells[col] : "";
}

}  // namespace

// Every shipped design expands and dry-runs: sph check reads every case, nothing runs.
TEST_F(StudyCli, EveryShippedDesignDryRuns) {
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(fs::path(SPH_SOURCE_DIR) / "designs")) {
    if (e.path().extension() != ".toml") continue;
    ++n;
    const Result r = study("run '" + e.path().string() + "' --db results/results.db --dry-run");
    EXPECT_EQ(r.code, 0) << e.path() << ": " << r.err;
    EXPECT_NE(r.out.find("total: "), std::string::npos) << e.path() << ": " << r.out;
    EXPECT_EQ(r.out.find("sph check failed"), std::string::npos) << e.path() << ": " << r.out;
    EXPECT_EQ(r.out.find(" ? "), std::string::npos) << e.path() << ": " << r.out;
  }
  EXPECT_GE(n, 8u);
  EXPECT_FALSE(fs::exists(db()));
  // paper.toml: the four scenes of the paper at dx = 2.5 mm, each with its particle count, and the cost
  const Result p = study("run '" SPH_SOURCE_DIR "/designs/paper.toml' --dry-run");
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_NE(p.out.find("study paper: 5 cases (1 with Eq. 34 companions)"), std::string::npos) << p.out;
  for (const char* s : {"scenes/flume.toml", "scenes/flume-baffles.toml", "scenes/flume-baffles-tall.toml", "scenes/flume-check-dams.toml"})
    EXPECT_NE(p.out.find(s), std::string::npos) << s;
  EXPECT_NE(p.out.find("  618813  "), std::string::npos) << p.out;  // material particles of the baffle strip W/6 at 2.5 mm
  EXPECT_NE(p.out.find("core-hours at sph check's rates"), std::string::npos) << p.out;
  EXPECT_EQ(p.out.find("slots (sph check)"), std::string::npos) << p.out;  // at 2.5 mm no slot is under 3 dx
  // the flagship at 10 mm (five cases: the paper's numerics and four others): 2.3 dx between each
  // side wall and rows 1 and 3's outer baffles; at 7 and 5 mm no slot
  const Result c = study("run '" SPH_SOURCE_DIR "/designs/convergence.toml' --dry-run");
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_NE(c.out.find("slots (sph check):\n- row 1: 0.02333 m (2.3 dx) between the wall at y = 0 and the baffle centred at y = 0.03333 m"),
            std::string::npos) << c.out;
  std::size_t once = 0;
  for (auto at = c.out.find("(5 cases)"); at != std::string::npos; at = c.out.find("(5 cases)", at + 1)) ++once;
  EXPECT_EQ(once, 4u) << c.out;
}

// The report of a real (tiny) flume study: the pressure profile on the first dam at the sample
// of its peak force, agreeing with the summary's peak; the volume, flow, energy and force plots.
TEST_F(StudyCli, FlumeReportHasThePressureProfileAtPeakForce) {
  std::ofstream(dir / "tiny-flume.toml") << tiny_flume;
  std::ofstream(dir / "dam.toml") << "[study]\nname = \"dam\"\nscene = \"tiny-flume.toml\"\n"
                                     "[sweep]\n\"check_dams.height\" = [0.02, 0.04]\n"
                                     "[eq34]\nalpha = [0.5, 2.5]\n";
  const Result r = study("run dam.toml --db results/results.db -j 2");
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_EQ(study("report dam.toml --db results/results.db --out reports").code, 0);
  const std::string md = slurp(dir / "reports" / "dam.md");
  ASSERT_NE(md.find("## Pressure on row 1 at peak force"), std::string::npos) << md;
  const auto cases = sql("SELECT c.id, c.check_dams_height FROM cases c JOIN study_cases sc ON sc.case_id = c.id "
                         "WHERE sc.role = 'case' ORDER BY c.check_dams_height");
  ASSERT_EQ(cases.rows.size(), 2u);
  const std::string after = md.substr(md.find("## Pressure on row 1 at peak force"));
  for (const auto& row : cases.rows) {
    const std::string id = row[0].s, start = "| `" + id + "` |";
    const auto m = sql("SELECT key, value FROM metrics WHERE run_id = (SELECT MAX(id) FROM runs WHERE case_id = '" + id +
                       "') AND key IN ('structure.dam1.lattice_peak_force_time_s', 'structure.dam1.lattice_peak_force_n', "
                       "'structure.dam1.peak_pressure_pa') ORDER BY key");
    ASSERT_EQ(m.rows.size(), 3u);
    EXPECT_EQ(cell(after, start, 2), "`dam1`");
    // the profile is taken at the sample of the summary's peak force, and has that force
    EXPECT_EQ(cell(after, start, 3), fmt::format("{:.4g}", m.rows[1].at(1).d)) << after;
    EXPECT_EQ(cell(after, start, 4), fmt::format("{:.4g}", m.rows[0].at(1).d)) << after;
    EXPECT_GT(m.rows[0].at(1).d, 0.0);
    // the largest face-averaged pressure is at most the summary's peak pressure (a maximum over all samples)
    EXPECT_LE(std::stod(cell(after, start, 5)), 1.0001 * m.rows[2].at(1).d / 1000.0) << after;
    // 10 lattice heights, the top one at 0.95 H
    EXPECT_EQ(cell(after, start, 7), fmt::format("{:.4g}", 0.95 * row[1].d)) << after;
  }
  // The Cases table's alpha: Eq. 34 read backwards, F / (rho v^2 sin(beta) h w), from the larger
  // dam's peak load and the companion's front velocity and depth at the gauge.
  const std::string cases_md = md.substr(md.find("## Cases"));
  std::size_t alpha_col = 0;
  while (alpha_col < 64 && cell(cases_md, "| case |", alpha_col) != "α = F / (ρ v² sin β h w)") ++alpha_col;
  ASSERT_LT(alpha_col, 64u) << cases_md;
  for (const auto& row : cases.rows) {
    const std::string id = row[0].s;
    const auto e = sql("SELECT density_kgpm3, velocity_mps, depth_m, width_m, beta_deg FROM eq34 WHERE case_id = '" + id +
                       "' LIMIT 1");
    const auto f = sql("SELECT MAX(value) FROM metrics WHERE run_id = (SELECT MAX(id) FROM runs WHERE case_id = '" + id +
                       "') AND key IN ('structure.dam1.peak_force_n', 'structure.dam2.peak_force_n')");
    ASSERT_EQ(e.rows.size(), 1u);
    const double rho = e.rows[0][0].d, v = e.rows[0][1].d, h = e.rows[0][2].d, w = e.rows[0][3].d,
                 beta = e.rows[0][4].d * std::numbers::pi / 180.0;
    EXPECT_GT(f.rows[0][0].d, 0.0);
    const double alpha = f.rows[0][0].d / (rho * v * v * std::sin(beta) * h * w);
    EXPECT_EQ(cell(cases_md, "| `" + id + "` |", alpha_col), fmt::format("{:.4g}", alpha)) << cases_md;
    // and in the study's view, for queries
    const auto view = sql("SELECT eq34_alpha_implied FROM v_dam WHERE case_id = '" + id + "'");
    ASSERT_EQ(view.rows.size(), 1u);
    EXPECT_NEAR(view.rows[0][0].d, alpha, 1e-12 * alpha);
  }
  const std::string dat = slurp(dir / "reports" / "plots" / "dam-pressure.dat");
  std::size_t points = 0;
  std::istringstream in(dat);
  for (std::string line; std::getline(in, line);) points += !line.empty() && line[0] != '#';
  EXPECT_EQ(points, 20u) << dat;
  for (const char* p : {"dam-pressure.png", "dam-volume.png", "dam-force.png", "dam-trend.png"})
    EXPECT_TRUE(fs::exists(dir / "reports" / "plots" / p)) << p;
  const std::string id = cases.rows[0][0].s;
  for (const std::string& p : {"dam-flow-" + id + ".png", "dam-energy-" + id + ".png"})
    EXPECT_TRUE(fs::exists(dir / "reports" / "plots" / p)) << p;
  EXPECT_NE(md.find("![pressure profile on row 1 at peak force](plots/dam-pressure.png)"), std::string::npos);
  EXPECT_EQ(md.find("Not plotted yet"), std::string::npos);
  // and the same bytes again
  const std::string png = slurp(dir / "reports" / "plots" / "dam-pressure.png");
  ASSERT_EQ(study("report dam --db results/results.db --out reports").code, 0);
  EXPECT_EQ(slurp(dir / "reports" / "dam.md"), md);
  EXPECT_TRUE(slurp(dir / "reports" / "plots" / "dam-pressure.png") == png);
}

// [study] scene = [...]: every case runs on each scene, and `scene` is the first axis.
TEST_F(StudyCli, SeveralScenesAreAnAxis) {
  std::ofstream(dir / "two.toml") << "[study]\nname = \"two\"\nscene = [\"" SPH_SOURCE_DIR "/designs/scenes/column-collapse.toml\", \"" SPH_SOURCE_DIR
                                     "/designs/scenes/hydrostatic-column.toml\"]\n"
                                     "[set]\n\"resolution.dx\" = 0.02\n\"run.end_time\" = 0.1\n\"run.snapshot_interval\" = 0.0\n"
                                     "[sweep]\n\"material.friction_angle\" = [26.0, 30.0]\n";
  const Result dry = study("run two.toml --db results/results.db --dry-run");
  ASSERT_EQ(dry.code, 0) << dry.err;
  EXPECT_NE(dry.out.find("4 cases"), std::string::npos) << dry.out;
  ASSERT_EQ(study("run two.toml --db results/results.db -j 2").code, 0);
  const auto v = sql("SELECT scene, material_friction_angle, status FROM v_two ORDER BY scene, material_friction_angle");
  ASSERT_EQ(v.rows.size(), 4u);
  EXPECT_EQ(v.rows[0][0].s, SPH_SOURCE_DIR "/designs/scenes/column-collapse.toml");
  EXPECT_EQ(v.rows[3][0].s, SPH_SOURCE_DIR "/designs/scenes/hydrostatic-column.toml");
  for (const auto& row : v.rows) EXPECT_EQ(row[2].s, "done");
  EXPECT_EQ(count("SELECT COUNT(DISTINCT particles) FROM runs"), 2) << "two scenes, two particle counts";
  ASSERT_EQ(study("report two --db results/results.db --out reports").code, 0);
  EXPECT_NE(slurp(dir / "reports" / "two.md").find("| `scene` | `material.friction_angle` |"), std::string::npos);
}

TEST_F(StudyCli, QueryRefusesAMissingDatabase) {
  const Result r = study("query --db results/results.db \"select 1\"");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--db = results/results.db: expected an existing database"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(db()));
}

// A bare design name is found in designs/ of the current folder, of the project (the nearest
// folder above holding designs/) and of the source tree; its scene relative to the design's own
// folder. The error names every place it looked.
TEST_F(StudyCli, DesignsAreFoundInTheProjectAndTheErrorSaysWhere) {
  fs::create_directories(dir / "designs" / "scenes");
  fs::create_directories(dir / "work" / "deep");
  fs::copy_file(SPH_SOURCE_DIR "/designs/scenes/column-collapse.toml", dir / "designs" / "scenes" / "c.toml");
  std::ofstream(dir / "designs" / "mine.toml") << "[study]\nname = \"mine\"\nscene = \"scenes/c.toml\"\n"
                                                  "[sweep]\n\"material.friction_angle\" = [26.0]\n";
  const Result r = study_in(dir / "work" / "deep", "run mine --dry-run");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("study mine: 1 cases"), std::string::npos) << r.out;
  EXPECT_EQ(study_in(dir / "work" / "deep", "run quick --dry-run").code, 0) << "a design of the source tree";
  const Result bad = study_in(dir / "work" / "deep", "run nosuch --dry-run");
  EXPECT_EQ(bad.code, 2);
  EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << bad.err;
  for (const std::string& where : {std::string("looked for nosuch, designs/nosuch[.toml], "), (dir / "designs" / "nosuch[.toml]").string(),
                                   std::string(SPH_SOURCE_DIR "/designs/nosuch[.toml]")})
    EXPECT_NE(bad.err.find(where), std::string::npos) << where << "\n" << bad.err;
}

// A report names the design and its scene from their designs/ folder on, whichever folder the
// study was run from (here designs/ itself, with paths relative to it).
TEST_F(StudyCli, TheReportNamesTheDesignFromItsDesignsFolderWhereverItRan) {
  fs::create_directories(dir / "designs" / "scenes");
  fs::copy_file(SPH_SOURCE_DIR "/designs/scenes/column-collapse.toml", dir / "designs" / "scenes" / "c.toml");
  std::ofstream(dir / "designs" / "mine.toml") << "[study]\nname = \"mine\"\nscene = \"scenes/c.toml\"\n"
                                                  "[set]\n\"resolution.dx\" = 0.02\n\"run.end_time\" = 0.05\n"
                                                  "\"run.snapshot_interval\" = 0.0\n"
                                                  "[sweep]\n\"material.friction_angle\" = [26.0]\n";
  ASSERT_EQ(study_in(dir / "designs", "run mine.toml --db ../results/results.db").code, 0) << slurp(dir / "err.txt");
  ASSERT_EQ(study("report mine --db results/results.db --out reports").code, 0) << slurp(dir / "err.txt");
  const std::string md = slurp(dir / "reports" / "mine.md");
  EXPECT_NE(md.find("Design `designs/mine.toml`, scene `designs/scenes/c.toml`."), std::string::npos)
      << md.substr(0, md.find("\n\n", 200));
}

TEST_F(StudyCli, VersionNamesTheEngineTheDatabaseRecords) {
  design("v", "[sweep]\n\"run.end_time\" = [0.1]\n");
  ASSERT_EQ(study("run v.toml --db results/results.db").code, 0);
  const std::string recorded = sql("SELECT engine_version FROM runs").rows.at(0).at(0).s;
  // What the engine itself says it is.
  std::string says;
  if (FILE* p = popen("'" SPH_BINARY "' --version", "r")) {
    char buf[256];
    while (fgets(buf, sizeof buf, p)) says += buf;
    pclose(p);
  }
  EXPECT_EQ("sph " + recorded + "\n", says);
  const Result r = study("--version");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out.find("study "), 0u) << r.out;
  EXPECT_NE(r.out.find("results/results.db: engine " + recorded + " (1 runs, the last started 20"), std::string::npos) << r.out;
}

// The dry run of the demo fits in 120 columns; each model's reason is printed once.
TEST_F(StudyCli, DryRunFitsIn120Columns) {
  const Result r = study("run '" SPH_SOURCE_DIR "/designs/quick.toml' --dry-run");
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream in(r.out);
  for (std::string line; std::getline(in, line);) EXPECT_LE(line.size(), 120u) << line;
  const auto times = [&](const std::string& s) {
    std::size_t n = 0;
    for (std::size_t at = 0; (at = r.out.find(s, at)) != std::string::npos; ++at) ++n;
    return n;
  };
  EXPECT_EQ(times("mirror-symmetric"), 1u) << r.out;  // the strip's reason, for 4 cases
  EXPECT_EQ(times("plane strain"), 1u) << r.out;      // the companion's
}

// series.path is relative to the database's folder: the results folder can move. Rows that
// hold an absolute path are still read.
TEST_F(StudyCli, SeriesPathsAreRelativeSoTheResultsFolderCanMove) {
  design("mv", "[sweep]\n\"material.friction_angle\" = [26.0, 30.0]\n\"run.end_time\" = [0.1]\n");
  ASSERT_EQ(study("run mv.toml --db results/results.db -j 2").code, 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM series WHERE path LIKE 'mv/%/series.h5'"), 2);
  fs::rename(dir / "results", dir / "moved");
  ASSERT_EQ(study("report mv --db moved/results.db --out reports").code, 0);
  const auto energy_plots = [&] {
    const std::string md = slurp(dir / "reports" / "mv.md");
    std::size_t n = 0;
    for (std::size_t at = 0; (at = md.find("![energies of case", at)) != std::string::npos; ++at) ++n;
    return n;
  };
  EXPECT_EQ(energy_plots(), 2u);
  {
    study::Store s((dir / "moved" / "results.db").string());
    s.exec("UPDATE series SET path = '" + (dir / "moved").string() + "/' || path WHERE run_id = 1");
  }
  fs::remove_all(dir / "reports");
  ASSERT_EQ(study("report mv --db moved/results.db --out reports").code, 0);
  EXPECT_EQ(energy_plots(), 2u);
}

// `.schema v_STUDY` lists one column per line.
TEST_F(StudyCli, ViewSchemaHasOneColumnPerLine) {
  design("sch", "[sweep]\n\"run.end_time\" = [0.1]\n");
  ASSERT_EQ(study("run sch.toml --db results/results.db").code, 0);
  const std::string schema = sql("SELECT sql FROM sqlite_master WHERE name = 'v_sch'").rows.at(0).at(0).s;
  const auto columns = sql("PRAGMA table_info(v_sch)").rows.size();
  EXPECT_GT(columns, 20u);
  EXPECT_GE(static_cast<std::size_t>(std::count(schema.begin(), schema.end(), '\n')), columns);
  std::istringstream in(schema);
  for (std::string line; std::getline(in, line);) EXPECT_LE(line.size(), 160u) << line;
}

namespace {

// One dataset of a series.h5 as h5dump prints it: every number after "DATA {".
std::vector<double> h5_dataset(const fs::path& file, const std::string& dataset) {
  const std::string cmd = "h5dump -m '%.17g' -w 0 -d '" + dataset + "' '" + file.string() + "' 2>/dev/null";
  std::string out;
  if (FILE* f = popen(cmd.c_str(), "r")) {
    char buf[4096];
    std::size_t n;
    while ((n = fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
    pclose(f);
  }
  std::vector<double> v;
  const auto at = out.find("DATA {");
  if (at == std::string::npos) return v;
  std::istringstream in(out.substr(at + 6, out.find('}', at) - at - 6));
  for (std::string tok; in >> tok;) {
    if (tok.find("):") != std::string::npos) continue;  // "(0):" index labels
    while (!tok.empty() && tok.back() == ',') tok.pop_back();
    if (!tok.empty()) v.push_back(std::stod(tok));
  }
  return v;
}

}  // namespace

// [replicas]: each replica is a case and a run of its own (replica 0 the scene itself, k > 0
// jittered with seed k); the view gives one row per case with each metric's mean, min and max
// over the replicas; the report prints mean (min–max); adding replicas runs only the new ones,
// and --force reruns every replica.
TEST_F(StudyCli, ReplicasRunAggregateAndResume) {
  const std::string sweep = "[sweep]\n\"material.friction_angle\" = [26.0, 34.0]\n\"run.end_time\" = [0.2]\n";
  design("plain", sweep);
  design("rep", sweep + "[replicas]\ncount = 2\njitter = 0.05\n");
  ASSERT_EQ(study("run plain.toml --db results/plain.db -j 2").code, 0);
  const Result r = study("run rep.toml --db results/results.db -j 2");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 4);
  // replica 0 is the case without [replicas] (same id); replica 1 its jittered sample
  const auto cases = sql("SELECT id, replica, case_group, scene_text FROM cases ORDER BY material_friction_angle, replica");
  ASSERT_EQ(cases.rows.size(), 4u);
  study::Store plain((dir / "results" / "plain.db").string());
  for (int k : {0, 2}) {
    EXPECT_EQ(cases.rows[k][1].i, 0);
    EXPECT_EQ(cases.rows[k][2].kind, study::Cell::null);
    EXPECT_EQ(plain.query("SELECT COUNT(*) FROM cases WHERE id = ?1", {cases.rows[k][0].s}).rows[0][0].i, 1);
    EXPECT_EQ(cases.rows[k][3].s.find("jitter"), std::string::npos);
    EXPECT_EQ(cases.rows[k + 1][1].i, 1);
    EXPECT_EQ(cases.rows[k + 1][2].s, cases.rows[k][0].s);
    EXPECT_NE(cases.rows[k + 1][3].s.find("jitter = 0.05"), std::string::npos);
    EXPECT_NE(cases.rows[k + 1][3].s.find("seed = 1"), std::string::npos);
  }
  // the view, by hand from the runs' rows
  const auto view = sql("SELECT case_id, replicas, replicas_done, status, front_position_m, front_position_m_min, "
                        "front_position_m_max, energy_kinetic_peak_j, energy_kinetic_peak_j_min, energy_kinetic_peak_j_max "
                        "FROM v_rep ORDER BY material_friction_angle");
  ASSERT_EQ(view.rows.size(), 2u);
  bool differ = false;
  for (std::size_t c = 0; c < 2; ++c) {
    const auto& row = view.rows[c];
    EXPECT_EQ(row[0].s, cases.rows[2 * c][0].s);
    EXPECT_EQ(row[1].i, 2);
    EXPECT_EQ(row[2].i, 2);
    EXPECT_EQ(row[3].s, "done");
    for (std::size_t m = 0; m < 2; ++m) {
      const char* key = m == 0 ? "front_position_m" : "energy.kinetic_peak_j";
      std::vector<double> v;
      for (std::size_t k = 0; k < 2; ++k)
        v.push_back(sql("SELECT value FROM metrics WHERE key = '" + std::string(key) + "' AND run_id = (SELECT MAX(id) FROM "
                        "runs WHERE case_id = '" + cases.rows[2 * c + k][0].s + "')").rows.at(0).at(0).d);
      differ = differ || v[0] != v[1];
      EXPECT_DOUBLE_EQ(row[4 + 3 * m].d, (v[0] + v[1]) / 2) << key;
      EXPECT_EQ(row[5 + 3 * m].d, std::min(v[0], v[1])) << key;
      EXPECT_EQ(row[6 + 3 * m].d, std::max(v[0], v[1])) << key;
    }
  }
  EXPECT_TRUE(differ) << "the jittered replicas gave the same numbers as the lattice";
  // the run order (the dry run lists it): replica 0 of every case before any replica 1
  const Result plan = study("run rep.toml --db results/results.db --dry-run");
  ASSERT_EQ(plan.code, 0) << plan.err;
  const auto listed = [&](int k) { return plan.out.find(cases.rows[k][0].s); };
  for (int k : {0, 2}) ASSERT_NE(listed(k + 1), std::string::npos) << plan.out;
  EXPECT_LT(std::max(listed(0), listed(2)), std::min(listed(1), listed(3))) << plan.out;
  // the report: mean (min–max)
  ASSERT_EQ(study("report rep.toml --db results/results.db --out reports").code, 0);
  const std::string md = slurp(dir / "reports" / "rep.md");
  const auto& v0 = view.rows[0];
  const std::string want = v0[5].d == v0[6].d ? fmt::format("{:.4g}", v0[4].d)
                                              : fmt::format("{:.4g} ({:.4g}–{:.4g})", v0[4].d, v0[5].d, v0[6].d);
  const auto at = md.find("\n| `" + v0[0].s + "` |");
  ASSERT_NE(at, std::string::npos) << md;
  EXPECT_NE(md.substr(at, md.find('\n', at + 1) - at).find("| " + want + " |"), std::string::npos) << want << "\n" << md;
  EXPECT_NE(md.find("Each case ran as 2 replicas"), std::string::npos);
  // three replicas: only the two new ones run
  const auto before = sql("SELECT id, case_id FROM runs ORDER BY id");
  design("rep", sweep + "[replicas]\ncount = 3\njitter = 0.05\n");
  ASSERT_EQ(study("run rep.toml --db results/results.db -j 2").code, 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 6);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs r JOIN cases c ON c.id = r.case_id WHERE c.replica = 2"), 2);
  for (const auto& row : before.rows)
    EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE case_id = '" + row[1].s + "'"), 1);
  EXPECT_EQ(count("SELECT COUNT(*) FROM v_rep WHERE replicas = 3 AND replicas_done = 3"), 2);
  // --force reruns every replica
  ASSERT_EQ(study("run rep.toml --db results/results.db --force -j 2").code, 0);
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs WHERE status = 'done'"), 12);
  EXPECT_EQ(count("SELECT COUNT(*) FROM v_rep"), 2);
}

// An interim report (`study report --partial`) of a study stopped part way: a case whose
// replica 0 is done but not its other replicas enters the tables and plots with the values of
// the replicas done, marked, and the report says how many such cases it shows; without
// --partial it shows only the cases whose replicas are all done.
TEST_F(StudyCli, APartialReportShowsCasesWithReplicaZeroDoneAndSaysSo) {
  design("rep", "[sweep]\n\"material.friction_angle\" = [26.0, 34.0]\n\"run.end_time\" = [0.2]\n"
                "[replicas]\ncount = 2\njitter = 0.05\n");
  ASSERT_EQ(study("run rep.toml --db results/results.db -j 2").code, 0) << slurp(dir / "err.txt");
  // the study as a stop leaves it: replica 1 of the 26° case interrupted
  const auto ids = sql("SELECT id, replica FROM cases WHERE material_friction_angle = 26.0 ORDER BY replica");
  ASSERT_EQ(ids.rows.size(), 2u);
  const std::string zero = ids.rows[0][0].s, one = ids.rows[1][0].s;
  {
    study::Store s(db().string());
    s.query("UPDATE runs SET status = 'interrupted' WHERE case_id = '" + one + "'");
  }
  const double front0 = sql("SELECT value FROM metrics WHERE key = 'front_position_m' AND run_id = (SELECT MAX(id) FROM "
                            "runs WHERE case_id = '" + zero + "')").rows.at(0).at(0).d;
  // the trend plot's data: one line per shown case, "friction_angle run-out ..."
  const auto trend_rows = [&](const std::string& out) {
    std::map<double, double> rows;
    std::istringstream in(slurp(dir / out / "plots" / "rep-trend.dat"));
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream f(line);
      double x = 0, y = 0;
      f >> x >> y;
      rows[x] = y;
    }
    return rows;
  };
  ASSERT_EQ(study("report rep.toml --db results/results.db --out full").code, 0);
  const std::string full = slurp(dir / "full" / "rep.md");
  EXPECT_EQ(full.find("Interim report"), std::string::npos);
  const auto full_rows = trend_rows("full");
  EXPECT_EQ(full_rows.size(), 1u);
  EXPECT_EQ(full_rows.count(26.0), 0u);

  const Result r = study("report rep.toml --db results/results.db --out partial --partial");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string md = slurp(dir / "partial" / "rep.md");
  EXPECT_NE(md.find("**Interim report** (`--partial`): a case is shown once its replica 0 is done. 1 of those shown has not "
                    "all 2 replicas done"), std::string::npos) << md;
  EXPECT_NE(md.find("1 done, 1 with some of their replicas done, 0 failed, 0 pending."), std::string::npos) << md;
  const auto at = md.find("\n| `" + zero + "` |");
  ASSERT_NE(at, std::string::npos) << md;
  const std::string row = md.substr(at, md.find('\n', at + 1) - at);
  EXPECT_NE(row.find("| 1 of 2 replicas done |"), std::string::npos) << row;
  EXPECT_NE(row.find(fmt::format("| {:.4g} |", front0)), std::string::npos) << front0 << "\n" << row;
  const auto rows = trend_rows("partial");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows.at(34.0), full_rows.at(34.0));
  // the plots' axis says whose range it draws
  EXPECT_NE(slurp(dir / "full" / "plots" / "rep-trend.gp").find("mean and range of 2 replicas"), std::string::npos);
  EXPECT_NE(slurp(dir / "partial" / "plots" / "rep-trend.gp").find("mean and range of the replicas done (of 2)"),
            std::string::npos);
}

// A design that refines Δx at the paper's numerics and changes the numerics at one Δx: the
// convergence section measures each numerics setting's error against the Richardson value of
// the Δx sweep (the speed-against-error picture: one point per Δx and per setting), checked by
// hand from the view; numerics against cost compares only the cases at the reference's Δx.
TEST_F(StudyCli, NumericsSettingsAreMeasuredAgainstTheRichardsonValueOfTheDxSweep) {
  std::ofstream(dir / "np.toml") << "[study]\nname = \"np\"\nscene = \"" SPH_SOURCE_DIR "/designs/scenes/column-collapse.toml\"\n"
                                    "[set]\n\"run.end_time\" = 0.2\n\"run.snapshot_interval\" = 0.0\n"
                                    "[zip]\n\"resolution.dx\" = [0.02, 0.04, 0.01, 0.02, 0.02]\n"
                                    "\"numerics.cfl\" = [0.2, 0.2, 0.2, 0.4, 0.3]\n";
  ASSERT_EQ(study("run np.toml --db results/results.db -j 2").code, 0) << slurp(dir / "err.txt");
  ASSERT_EQ(study("report np --db results/results.db --out reports").code, 0) << slurp(dir / "err.txt");
  const std::string md = slurp(dir / "reports" / "np.md");
  const auto view = sql("SELECT case_id, resolution_dx, numerics_cfl, front_position_m, run_wall_s FROM v_np ORDER BY rowid");
  ASSERT_EQ(view.rows.size(), 5u);
  // the Richardson value of the front from 40, 20, 10 mm at the paper's C_CFL (Celik et al. 2008, a
  // constant ratio 2)
  std::map<double, double> front;
  for (const auto& r : view.rows)
    if (r[2].d == 0.2) front[r[1].d] = r[3].d;
  const double f1 = front.at(0.01), f2 = front.at(0.02), f3 = front.at(0.04);
  const double p = std::abs(std::log(std::abs((f3 - f2) / (f2 - f1)))) / std::log(2.0), ext = f1 + (f1 - f2) / (std::pow(2.0, p) - 1);
  ASSERT_TRUE(p > 0.5 && p < 2.5) << "the front is not in the asymptotic range here: p = " << p;
  const auto at = md.find("#### Numerics against the Richardson values");
  ASSERT_NE(at, std::string::npos) << md;
  const std::string table = md.substr(at, md.find("\n\n", md.find("| case |", at)) - at);
  const std::string dat = slurp(dir / "reports" / "plots" / "np-error.dat");
  const std::string gp = slurp(dir / "reports" / "plots" / "np-error.gp");
  for (const auto& r : view.rows) {
    if (r[2].d == 0.2) continue;
    const double error = (r[3].d - ext) / std::abs(ext);
    const auto k = table.find("| `" + r[0].s + "` |");
    ASSERT_NE(k, std::string::npos) << r[0].s << "\n" << table;
    const std::string line = table.substr(k, table.find('\n', k) - k);
    EXPECT_NE(line.find(fmt::format("| {:+.2g}% |", 100 * error)), std::string::npos) << "error " << error << "\n" << line;
    // its point in the plot's data, in the colour of the front's line (the first: linetype 1)
    const auto b = dat.find("# " + r[0].s + " numerics.cfl=" + fmt::format("{:g}", r[2].d) + " (front_position_m)\n");
    ASSERT_NE(b, std::string::npos) << dat;
    std::istringstream point(dat.substr(dat.find('\n', b) + 1));
    double wall = 0, err = 0;
    point >> wall >> err;
    EXPECT_NEAR(err, std::abs(error), 1e-9 * std::abs(error)) << r[0].s;
    EXPECT_GT(wall, 0);
    const auto title = gp.find(fmt::format(" ps 1.5 title 'numerics.cfl={:g} at dx=0.02'", r[2].d));
    ASSERT_NE(title, std::string::npos) << gp;
    EXPECT_EQ(gp.rfind("with points lc 1 pt ", title), gp.rfind("with ", title)) << gp;
  }
  // the settings are points of the Δx sweep, not groups of one resolution each
  EXPECT_EQ(md.find("Richardson extrapolation needs 3"), std::string::npos) << md;
  const auto num = md.find("## Numerics against cost");
  ASSERT_NE(num, std::string::npos);
  const std::string section = md.substr(num, md.find("\n## ", num + 3) - num);
  EXPECT_NE(section.find("Only the cases at the reference's resolution.dx = 0.02 are compared; 2 other cases are not."),
            std::string::npos)
      << section;
  std::size_t rows = 0;
  for (std::size_t k = section.find("\n| `"); k != std::string::npos; k = section.find("\n| `", k + 1)) ++rows;
  EXPECT_EQ(rows, 3u) << "the reference and the two settings at its dx\n" << section;
}

// Numerics against cost: each case's change of every design value against the first case, its
// speed-up in steps, and whether the change lies outside the replicas' spread, each checked by
// hand from the view's mean, min and max.
TEST_F(StudyCli, NumericsAgainstCostComparesEachSettingWithTheFirst) {
  design("num", "[zip]\n\"numerics.cfl\" = [0.2, 0.4, 0.2]\n\"numerics.sound_speed\" = [35.0, 35.0, 50.0]\n"
                "[sweep]\n\"run.end_time\" = [0.2]\n[replicas]\ncount = 2\njitter = 0.05\n");
  const Result r = study("run num.toml --db results/results.db -j 2");
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_EQ(study("report num --db results/results.db --out reports").code, 0);
  const std::string md = slurp(dir / "reports" / "num.md");
  const auto at = md.find("## Numerics against cost");
  ASSERT_NE(at, std::string::npos) << md;
  const std::string section = md.substr(at, md.find("\n## ", at + 3) - at);
  const auto view = sql("SELECT case_id, steps, front_position_m, front_position_m_min, front_position_m_max FROM v_num "
                        "ORDER BY rowid");
  ASSERT_EQ(view.rows.size(), 3u);
  const auto& ref = view.rows[0];
  auto line_of = [&](const std::string& id) {
    const auto k = section.find("\n| `" + id + "`");
    return k == std::string::npos ? std::string() : section.substr(k + 1, section.find('\n', k + 1) - k - 1);
  };
  EXPECT_NE(line_of(ref[0].s).find("(reference)"), std::string::npos) << section;
  for (std::size_t c = 1; c < 3; ++c) {
    const auto& v = view.rows[c];
    const std::string line = line_of(v[0].s);
    ASSERT_FALSE(line.empty()) << v[0].s << "\n" << section;
    EXPECT_NE(line.find(fmt::format("| {:.4g} |", ref[1].d / v[1].d)), std::string::npos) << "speed-up in steps\n" << line;
    const double change = 100 * (v[2].d - ref[2].d) / std::abs(ref[2].d);
    const bool outside = std::abs(v[2].d - ref[2].d) > 0.5 * (v[4].d - v[3].d) + 0.5 * (ref[4].d - ref[3].d);
    EXPECT_NE(line.find(fmt::format("| {:+.2g}%{} |", change, outside ? " *" : "")), std::string::npos)
        << "front_position_m's change " << change << (outside ? " (outside)" : " (inside)") << "\n" << line;
  }
  // E_D/E_P(0), from each replica's run
  auto ratios = [&](const std::string& id) {
    std::vector<double> out;
    for (const auto& run : sql("SELECT MAX(r.id) FROM runs r JOIN cases c ON c.id = r.case_id WHERE c.id = '" + id +
                               "' OR c.case_group = '" + id + "' GROUP BY c.id").rows) {
      auto metric = [&](const char* key) {
        return sql(fmt::format("SELECT value FROM metrics WHERE run_id = {} AND key = '{}'", run[0].i, key)).rows.at(0).at(0).d;
      };
      out.push_back(metric("energy.dissipated_final_j") / metric("energy.potential_initial_j"));
    }
    return out;
  };
  const auto ref_ratio = ratios(ref[0].s);
  ASSERT_EQ(ref_ratio.size(), 2u);
  auto mean = [](const std::vector<double>& v) { return (v[0] + v[1]) / 2; };
  auto half = [](const std::vector<double>& v) { return std::abs(v[0] - v[1]) / 2; };
  int outside_seen = 0;
  for (std::size_t c = 1; c < 3; ++c) {
    const auto x = ratios(view.rows[c][0].s);
    const double change = 100 * (mean(x) - mean(ref_ratio)) / std::abs(mean(ref_ratio));
    const bool outside = std::abs(mean(x) - mean(ref_ratio)) > half(x) + half(ref_ratio);
    outside_seen += outside;
    EXPECT_NE(line_of(view.rows[c][0].s).find(fmt::format("| {:+.2g}%{} |", change, outside ? " *" : "")), std::string::npos)
        << "E_D/E_P(0)'s change " << change << (outside ? " (outside)" : " (inside)") << "\n" << section;
  }
  std::cout << outside_seen << " of 2 settings moved E_D/E_P(0) beyond the spread\n";
  // C_CFL 0.4 takes half the steps of 0.2 (Eq. 27); c = 50 m/s takes 50/35 times as many
  EXPECT_NEAR(ref[1].d / view.rows[1][1].d, 2.0, 0.01);
  EXPECT_NEAR(ref[1].d / view.rows[2][1].d, 35.0 / 50.0, 0.01);
  EXPECT_NE(section.find("spread (±, reference)"), std::string::npos) << section;
}

// A database of schema version 1 (no replica column) opens, migrates, and its view still has
// one row per case with its metrics (mean = the run's value).
TEST_F(StudyCli, ADatabaseWithoutReplicasKeepsWorking) {
  design("old", "[sweep]\n\"run.end_time\" = [0.1]\n");
  ASSERT_EQ(study("run old.toml --db results/results.db").code, 0);
  const double front = sql("SELECT value FROM metrics WHERE key = 'front_position_m'").rows.at(0).at(0).d;
  {  // back to version 1, as an older study left it
    study::Store s(db().string());
    s.exec("DROP VIEW v_old; ALTER TABLE cases DROP COLUMN replica; ALTER TABLE cases DROP COLUMN case_group; "
           "PRAGMA user_version = 1");
  }
  ASSERT_EQ(study("run old.toml --db results/results.db").code, 0);  // nothing to run
  EXPECT_EQ(count("SELECT COUNT(*) FROM runs"), 1);
  EXPECT_EQ(count("PRAGMA user_version"), 2);
  const auto v = sql("SELECT replicas, replicas_done, status, front_position_m FROM v_old").rows;
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0][0].i, 1);
  EXPECT_EQ(v[0][2].s, "done");
  EXPECT_EQ(v[0][3].d, front);
  ASSERT_EQ(study("report old --db results/results.db --out reports").code, 0);
}

// A tiny 3D flume (dx = 10 mm, a few hundred particles): one row of baffles 0.02 m wide and
// tall at 0.25 m, `width` wide with `volume` m3 released, gauge g1 before the row and flow
// plane p1 at its face.
std::string tiny_baffles(double width, double volume, const std::string& centres, double end_time, double snapshots) {
  return fmt::format(R"(
[run]
dimension = 3
end_time = {}
output_interval = 0.01
snapshot_interval = {}
stop_at_rest = false
measure_runout = false
[resolution]
dx = 0.01
[flume]
slope = 26.0
length = 0.4
width = {}
runout_length = 0.1
[container]
length = 0.15
volume = {}
height = 0.15
[[baffles]]
distance = 0.25
height = 0.02
width = 0.02
thickness = 0.02
centres = [{}]
[[gauges]]
name = "g1"
distance = 0.22
[[flow_planes]]
name = "p1"
distance = 0.25
)", end_time, snapshots, width, volume, centres);
}

// The paper's H/h from a tiny baffle-height study: the height H* at which the largest depth
// before row 1 just reaches the baffles' top, d(H) = H, linear between the tallest overtopped
// height and the next, over the companion's approach depth h; each depth taken by hand from
// the runs' series.h5. A design that still sets the volume rule's key is refused.
TEST_F(StudyCli, ThePapersRatioIsTheHeightThePileUpJustReaches) {
  std::ofstream(dir / "tiny-baffles.toml") << tiny_baffles(0.06, 0.0006, "0.03", 0.45, 0.0);
  const std::string design = "[study]\nname = \"bh\"\nscene = \"tiny-baffles.toml\"\n"
                             "[sweep]\n\"baffles.height\" = [0.02, 0.1]\n[eq34]\nalpha = [0.5, 2.5]\n";
  std::ofstream(dir / "bh.toml") << design;
  const Result r = study("run bh.toml --db results/results.db -j 2");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rows = sql("SELECT c.baffles_height, r.out_dir FROM cases c JOIN study_cases sc ON sc.case_id = c.id "
                        "JOIN runs r ON r.case_id = c.id WHERE sc.role = 'case' ORDER BY c.baffles_height").rows;
  ASSERT_EQ(rows.size(), 2u);
  const auto largest = [&](const std::string& out, const std::string& gauge) {
    const auto d = h5_dataset(fs::path(out) / "series.h5", "/gauges/" + gauge + "/depth");
    EXPECT_GT(d.size(), 10u);
    return d.empty() ? NAN : *std::max_element(d.begin(), d.end());
  };
  const double ha = rows[0][0].d, hb = rows[1][0].d, da = largest(rows[0][1].s, "g1"), db = largest(rows[1][1].s, "g1");
  // the scene brackets H*: the 20 mm baffles are overtopped, the 0.1 m ones hold the pile-up
  ASSERT_GE(da, ha);
  ASSERT_LT(db, hb);
  const auto comp = sql("SELECT r.out_dir, c.companion_gauge FROM cases c JOIN runs r ON r.case_id = c.companion_id "
                        "WHERE c.baffles_height IS NOT NULL LIMIT 1").rows.at(0);
  const double h = largest(comp[0].s, comp[1].s);
  ASSERT_GT(h, 0.0);
  const double star = ha + (hb - ha) * (da - ha) / ((da - ha) - (db - hb));
  ASSERT_EQ(study("report bh --db results/results.db --out reports").code, 0);
  const std::string md = slurp(dir / "reports" / "bh.md");
  const std::string want = fmt::format("H*/h = {:.4g}, H* = {:.4g} m: overtopped at H = {:.4g} m (d = {:.4g} m), not at "
                                       "H = {:.4g} m (d = {:.4g} m); h = {:.4g} m; the paper's reading, the tallest case's "
                                       "depth over h: {:.4g} / {:.4g} = {:.4g}.",
                                       star / h, star, ha, da, hb, db, h, db, h, db / h);
  EXPECT_NE(md.find(want), std::string::npos) << want << "\n" << md;
  EXPECT_NE(md.find("**The paper's ratio**"), std::string::npos);
  EXPECT_NE(md.find("**Sweep rule**"), std::string::npos);
  // the sweep rule by hand: a step's fall against tol (5%) of the companion's value of the trend metric
  const auto metric = [&](const std::string& out, const std::string& key) {
    return sql("SELECT m.value FROM metrics m JOIN runs r ON r.id = m.run_id WHERE r.out_dir = '" + out + "' AND m.key = '" +
               key + "'").rows.at(0).at(0).d;
  };
  const std::string ykey = metric(rows[0][1].s, "runout_m") > 0 || metric(rows[1][1].s, "runout_m") > 0 ? "runout_m"
                                                                                                          : "front_position_m";
  const double ya = metric(rows[0][1].s, ykey), yb = metric(rows[1][1].s, ykey), ref = metric(comp[0].s, ykey);
  ASSERT_GT(ref, 0.0);
  const std::string of = fmt::format("of its value without baffles, {:.4g} m", ref);
  const std::string sweep = ya - yb > 0.05 * ref
                                ? fmt::format("not reached: {} still falls by more than 5% ({}) at the tallest baffles, from "
                                              "{:.4g} to {:.4g} m.",
                                              ykey == "runout_m" ? "run-out" : "front position", of, ya, yb)
                                : fmt::format("critical H = {:.4g} m (H/h = {:.4g}, h = {:.4g} m): ", ha, ha / h, h);
  EXPECT_NE(md.find("sweep rule (one run per case: no spread measured): " + sweep), std::string::npos) << sweep << "\n" << md;
  // the volume rule's key is gone: exit 2 and one line naming it
  std::ofstream(dir / "bh.toml") << design << "[report]\noverflow_fraction = 0.01\n";
  const Result bad = study("run bh.toml --db results/results.db --dry-run");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("report.overflow_fraction = 0.01"), std::string::npos) << bad.err;
  EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << bad.err;
}

namespace {

// The distinct colours (RGB) of the pixels left of `fraction` of a PNG's width, as gnuplot's png
// terminal writes it (8 bits per channel, not interlaced; grey, RGB or a palette, with alpha
// or not): the image decoded (zlib, then each row's filter undone). Empty when the file is not
// such a PNG.
using Rgb = std::array<unsigned char, 3>;
std::set<Rgb> png_colours(const fs::path& file, double fraction = 1.0) {
  const std::string d = slurp(file);
  std::set<Rgb> colours;
  if (d.size() < 8 || d.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0) return colours;
  const auto byte = [&](std::size_t k) { return static_cast<unsigned>(static_cast<unsigned char>(d[k])); };
  const auto u32 = [&](std::size_t k) { return byte(k) << 24 | byte(k + 1) << 16 | byte(k + 2) << 8 | byte(k + 3); };
  std::size_t w = 0, h = 0, channels = 0;
  unsigned type = 0, depth = 0, interlace = 1;
  std::string idat, palette;
  for (std::size_t i = 8; i + 12 <= d.size();) {
    const std::size_t n = u32(i);
    const std::string tag = d.substr(i + 4, 4);
    if (tag == "IHDR") {
      w = u32(i + 8);
      h = u32(i + 12);
      depth = byte(i + 16);
      type = byte(i + 17);
      interlace = byte(i + 20);
    } else if (tag == "PLTE") palette = d.substr(i + 8, n);
    else if (tag == "IDAT") idat += d.substr(i + 8, n);
    i += 12 + n;
  }
  channels = type == 0 || type == 3 ? 1 : type == 2 ? 3 : type == 4 ? 2 : type == 6 ? 4 : 0;
  if (depth != 8 || channels == 0 || interlace != 0 || w == 0 || h == 0) return colours;
  const std::size_t stride = w * channels;
  std::vector<unsigned char> raw((stride + 1) * h);
  uLongf size = raw.size();
  if (uncompress(raw.data(), &size, reinterpret_cast<const Bytef*>(idat.data()), idat.size()) != Z_OK || size != raw.size())
    return colours;
  std::vector<unsigned char> prev(stride, 0), row(stride);
  for (std::size_t y = 0; y < h; ++y) {
    const unsigned filter = raw[y * (stride + 1)];
    const unsigned char* in = &raw[y * (stride + 1) + 1];
    if (filter > 4) return {};
    for (std::size_t x = 0; x < stride; ++x) {
      const int a = x >= channels ? row[x - channels] : 0, b = prev[x], c = x >= channels ? prev[x - channels] : 0;
      const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
      const int paeth = pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
      const int predictor = filter == 0 ? 0 : filter == 1 ? a : filter == 2 ? b : filter == 3 ? (a + b) / 2 : paeth;
      row[x] = static_cast<unsigned char>(in[x] + predictor);
    }
    for (std::size_t x = 0; x < fraction * static_cast<double>(w); ++x) {
      const unsigned char* px = &row[x * channels];
      if (type == 3 && 3u * px[0] + 2 < palette.size())
        colours.insert({static_cast<unsigned char>(palette[3 * px[0]]), static_cast<unsigned char>(palette[3 * px[0] + 1]),
                        static_cast<unsigned char>(palette[3 * px[0] + 2])});
      else if (type == 2 || type == 6) colours.insert({px[0], px[1], px[2]});
      else if (type == 0 || type == 4) colours.insert({px[0], px[0], px[0]});
    }
    prev = row;
  }
  return colours;
}

// Colours that are not grey: the colour map's, not the axes', the text's or the structures'.
std::size_t chromatic(const std::set<Rgb>& colours) {
  return static_cast<std::size_t>(std::count_if(colours.begin(), colours.end(), [](const Rgb& c) { return c[0] != c[1] || c[1] != c[2]; }));
}

}  // namespace

// The pictures of a real (tiny) baffle study: two baffle heights on a 3D flume whose two
// baffles make it a mirror strip, and the companion without them (plane strain). Per case a
// deposit and a side view, and the page of all deposits: each a PNG with colour left of its
// colour bar (the data drawn in a colour map, not a blank frame), linked from the report; the
// deposit binned holds the volume released.
TEST_F(StudyCli, BaffleReportHasPicturesOfTheFlow) {
  std::ofstream(dir / "strip.toml") << tiny_baffles(0.12, 0.0012, "0.03, 0.09", 0.35, 0.05);
  std::ofstream(dir / "pics.toml") << "[study]\nname = \"pics\"\nscene = \"strip.toml\"\n"
                                      "[sweep]\n\"baffles.height\" = [0.02, 0.08]\n[eq34]\nalpha = [0.5, 2.5]\n";
  const Result r = study("run pics.toml --db results/results.db -j 2");
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_EQ(study("report pics --db results/results.db --out reports").code, 0);
  const std::string md = slurp(dir / "reports" / "pics.md");
  ASSERT_NE(md.find("## Deposits and side views"), std::string::npos) << md;
  const auto cases = sql("SELECT sc.case_id, sc.role, m.text FROM study_cases sc JOIN runs r ON r.case_id = sc.case_id "
                         "JOIN metrics m ON m.run_id = r.id AND m.key = 'model.kind' WHERE sc.study = 'pics' ORDER BY sc.ord").rows;
  ASSERT_EQ(cases.size(), 3u);
  std::vector<std::string> pictures{"pics-deposits.png"};
  for (const auto& c : cases) {
    EXPECT_EQ(c[2].s, c[1].s == "companion" ? "2d" : "strip") << c[0].s;
    for (const char* kind : {"deposit", "side"}) pictures.push_back(fmt::format("pics-{}-{}.png", kind, c[0].s));
  }
  for (const auto& p : pictures) {
    const fs::path file = dir / "reports" / "plots" / p;
    ASSERT_TRUE(fs::exists(file)) << p;
    EXPECT_GT(fs::file_size(file), 5000u) << p;
    // the drawing, left of the colour bar (at 0.86 of the width and beyond): several of the
    // colour map's shades, or the plane-strain profile's fill and outline
    const bool profile = p.find("deposit-" + cases[0][0].s) != std::string::npos;
    EXPECT_GE(chromatic(png_colours(file, 0.8)), profile ? 2u : 5u) << p;
    EXPECT_NE(md.find("(plots/" + p + ")"), std::string::npos) << p << "\n" << md;
  }
  // the strip reflected to the full width, and the volume released (0.0012 m3) binned within
  // the lattice's fit to the container and the compression (a few per cent)
  const auto id = cases[1][0].s;
  const double fraction = sql("SELECT m.value FROM metrics m JOIN runs r ON r.id = m.run_id WHERE r.case_id = '" + id +
                              "' AND m.key = 'model.width_fraction'").rows.at(0).at(0).d;
  ASSERT_LT(fraction, 1.0);
  const std::string line = md.substr(md.find("![deposit of case " + id));
  const std::string strip = fmt::format("![deposit of case {}: mirror strip of 1/{} of the width, reflected to the full width, ", id,
                                        std::lround(1 / fraction));
  ASSERT_EQ(line.find(strip), 0u) << line;
  const double binned = std::stod(line.substr(strip.size()));
  EXPECT_NEAR(binned, 0.0012, 0.05 * 0.0012) << line;
  // the side view at the snapshot nearest row 1's peak load (snapshots every 0.05 s)
  const std::string series = sql("SELECT s.path FROM series s JOIN runs r ON r.id = s.run_id WHERE r.case_id = '" + id +
                                 "' ORDER BY r.id DESC LIMIT 1").rows.at(0).at(0).s;
  const auto t = study::read_series((dir / "results" / series).string(), "time");
  const auto f = study::read_series((dir / "results" / series).string(), "structures/row1/force_boundary");
  ASSERT_TRUE(t && f && !f->empty()) << series;
  const double peak = (*t)[std::max_element(f->begin(), f->end()) - f->begin()];
  const std::string side = md.substr(md.find("![side view of case " + id));
  const double shown = std::stod(side.substr(side.find("at t = ") + 7));
  EXPECT_LE(std::abs(shown - peak), 0.025 + 1e-9) << side;
  EXPECT_NE(side.find(fmt::format("nearest the peak load on row1 at {:.4g} s", peak)), std::string::npos) << side;
}
