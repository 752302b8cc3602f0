#pragma once
// The study subcommands: plan (design -> cases), run (local pool or Slurm), collect, status,
// query and report. main.cpp only parses the command line.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "case_id.hpp"
#include "design.hpp"
#include "runner.hpp"
#include "store.hpp"

namespace study {

struct Tools {
  std::string sph;      // the sph executable
  std::string mpirun;   // mpirun
  std::string source_dir;  // for git describe (study --version)
};

struct PlannedCase {
  std::string id;
  std::string role;        // "case" or "companion" (Eq. 34 reference without structures)
  std::string canonical;   // canonical resolved scene text, hashed into the id
  std::vector<CaseSpec::Param> params;
  std::string params_json;
  std::string companion_id, companion_gauge;
  std::optional<double> structure_width_m;
  int replica = 0;         // [replicas]: 0 the scene itself, k > 0 its lattice jittered with seed k
  std::string group;       // the id of replica 0: what the replicas are samples of
};

// Design -> resolved cases (each replica its own case), companions first, duplicates (equal
// ids) dropped.
std::vector<PlannedCase> plan(const Design& d, const Resolver& resolve);

struct RunOptions {
  std::filesystem::path db = "results/results.db";
  int jobs = 0, ranks = 0, threads = 0;  // 0: from the design
  bool dry_run = false, force = false, retry_failed = false, oversubscribe = false;
  bool kill_stale = false;              // stop engines whose study died instead of waiting for them
  bool engines_die_with_study = false;  // an engine gets SIGTERM when its study dies
  std::string launcher = "local";
  bool submit = true;  // slurm: run sbatch on the script
};

// summary.toml, resolved.toml and the stderr tail of a finished case folder, as stored.
RunOutcome read_outcome(const std::filesystem::path& dir, int exit_code, double wall_s, bool timed_out);

std::string engine_version(const Tools& tools);

// The run folder of a case: next to the database, results/STUDY/CASE.
std::filesystem::path case_dir(const std::filesystem::path& db, const std::string& study, const std::string& id);

int cmd_run(const Design& d, const RunOptions& o, const Tools& tools);
int cmd_collect(const std::filesystem::path& db, const std::string& study);
int cmd_status(const std::filesystem::path& db, const std::string& study);
// `study --version`: the engine version this study records for its runs, and the versions
// that the database's runs were made with.
int cmd_version(const Tools& tools, const std::filesystem::path& db);
int cmd_query(const std::filesystem::path& db, const std::string& sql, const std::string& format);

// Eq. 34 rows of every structure case of a study whose companion has finished.
void update_eq34(Store& store, const std::string& study, const std::vector<double>& alpha, double beta);

}  // namespace study
