#pragma once
// The SQLite store (results/results.db): one schema migrated by version, WAL mode, a busy
// timeout, and one transaction per change so that a failed case never leaves half a record.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

struct sqlite3;

namespace study {

// A cell of a query result.
struct Cell {
  enum Kind { null, integer, real, text } kind = null;
  std::int64_t i = 0;
  double d = 0;
  std::string s;
  std::string str() const;  // null -> "", reals in shortest round-trip form
  std::optional<double> number() const;
};

struct Table {
  std::vector<std::string> columns;
  std::vector<std::vector<Cell>> rows;
};

// One summary.toml entry as stored: numbers in value, strings in text.
struct Metric {
  std::string key;
  std::optional<double> value;
  std::string text;
  std::string unit;
};

// What one finished (or failed) run left behind.
struct RunOutcome {
  std::string status;  // done | failed | interrupted
  int exit_code = 0;
  double wall_time_s = 0;
  std::string end_reason;
  std::string resolved_scene;
  std::string stderr_tail;
  std::string series_path;
  std::vector<Metric> metrics;
};

struct CaseRecord {
  std::string id;
  std::string scene_text;   // canonical resolved scene
  std::string params_json;
  std::vector<std::pair<std::string, std::string>> typed;  // axis key -> SQL literal
  std::string companion_id;   // empty: none
  std::string companion_gauge;
  std::optional<double> structure_width_m;
  int replica = 0;
  std::string group;  // the id of replica 0; empty: this case's own
};

// What a case folder holds of an engine (engine_lock.hpp): none, a live one (its lock is
// held), or one that has exited and left engine.done; run_id is the run it was started for.
struct FolderEngine {
  enum State { none, alive, exited } state = none;
  long run_id = 0;
};

struct RunStart {
  std::string case_id, study, host, engine_version, launcher, out_dir, job_id;
  int ranks = 1, threads = 0;
  long pid = 0;
};

class Store {
 public:
  explicit Store(const std::string& path);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  static constexpr int schema_version = 2;

  void exec(const std::string& sql);
  // Runs SQL with ?1, ?2, ... bound to `args` (text), and returns the rows.
  Table query(const std::string& sql, const std::vector<std::string>& args = {});

  // The study row, its cases and their typed parameter columns, in one transaction.
  void record_study(const std::string& name, const std::string& description,
                    const std::string& design_path, const std::string& design_text,
                    const std::string& scene_path, const std::string& axes_json,
                    const std::vector<std::pair<CaseRecord, std::string>>& cases_and_roles);

  enum class Claim { claimed, done, failed, busy, adopted };
  // Atomically decides whether this process runs the case. A 'running' run of a process on this
  // host that died is `adopted` when `folder` holds its engine (alive or exited): its row
  // passes to this process (start.pid) and run_id is its id. Other runs of dead processes
  // become 'interrupted'. Then: `busy` when another live process holds the case or a live
  // engine that no run accounts for holds its folder; `done` when a finished run exists
  // (unless force); `failed` when the last run failed (unless force or retry_failed);
  // otherwise inserts a 'running' row and returns its id.
  Claim claim(const RunStart& start, bool force, bool retry_failed, std::int64_t& run_id,
              const FolderEngine& folder = {});
  // A run submitted to a scheduler: recorded as 'submitted' until `study collect`.
  std::int64_t add_submitted(const RunStart& start);
  void finish(std::int64_t run_id, const RunOutcome& outcome);

  // Eq. 34 rows of a case, replaced as a whole.
  void record_eq34(const std::string& case_id, const std::vector<std::vector<double>>& rows);

  // A file as series.path stores it: relative to the database's folder when inside it (a
  // results folder can move), else as given; and back to a path to open (absolute rows, as
  // older databases hold, stay as they are).
  std::string stored_path(const std::string& file) const;
  std::string file_of(const std::string& stored) const;

  // Recreates the view v_<study>: one row per case (its replicas together), parameters, and
  // each metric's mean over the done replicas with its min and max (KEY, KEY_min, KEY_max).
  void refresh_view(const std::string& study);

 private:
  void migrate();
  sqlite3* db_ = nullptr;
  std::string path_;
};

std::string sql_quote(const std::string& s);
std::string column_name(const std::string& key);  // "gauge.g1.max_depth_m" -> gauge_g1_max_depth_m

// Query results in the three output formats of `study query`.
std::string format_table(const Table& t);
std::string format_csv(const Table& t);
std::string format_json(const Table& t);

}  // namespace study
