#include "store.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <stdexcept>

#include <fmt/format.h>
#include <sqlite3.h>

#include "engine_lock.hpp"

namespace study {
namespace {

struct Stmt {
  sqlite3_stmt* s = nullptr;
  Stmt(sqlite3* db, const std::string& sql) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr) != SQLITE_OK)
      throw std::runtime_error(fmt::format("sqlite: {}: {}", sqlite3_errmsg(db), sql.substr(0, 200)));
  }
  ~Stmt() { sqlite3_finalize(s); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
};

// Schema migrations: migrations[v] takes the database from version v to v + 1.
const char* const migrations[] = {
    R"SQL(
CREATE TABLE studies(
  name TEXT PRIMARY KEY, description TEXT, design_path TEXT, design_text TEXT,
  scene_path TEXT, axes_json TEXT);
CREATE TABLE cases(
  id TEXT PRIMARY KEY, scene_text TEXT NOT NULL, params_json TEXT NOT NULL,
  companion_id TEXT, companion_gauge TEXT, structure_width_m REAL);
CREATE TABLE study_cases(
  study TEXT NOT NULL, case_id TEXT NOT NULL, ord INTEGER NOT NULL, role TEXT NOT NULL,
  PRIMARY KEY(study, case_id));
CREATE TABLE runs(
  id INTEGER PRIMARY KEY, case_id TEXT NOT NULL, study TEXT, status TEXT NOT NULL,
  exit_code INTEGER, wall_time_s REAL, ranks INTEGER, threads INTEGER, particles INTEGER,
  steps INTEGER, end_reason TEXT, engine_version TEXT, host TEXT, pid INTEGER, launcher TEXT,
  job_id TEXT, started_at TEXT, finished_at TEXT, out_dir TEXT, resolved_scene TEXT,
  stderr_tail TEXT);
CREATE INDEX runs_case ON runs(case_id, id);
CREATE TABLE metrics(
  run_id INTEGER NOT NULL, key TEXT NOT NULL, value REAL, text TEXT, unit TEXT,
  PRIMARY KEY(run_id, key));
CREATE TABLE series(run_id INTEGER PRIMARY KEY, path TEXT NOT NULL);
CREATE TABLE eq34(
  case_id TEXT NOT NULL, alpha REAL NOT NULL, density_kgpm3 REAL, velocity_mps REAL,
  depth_m REAL, width_m REAL, beta_deg REAL, force_n REAL, peak_force_n REAL, ratio REAL,
  PRIMARY KEY(case_id, alpha));
)SQL",
    // Replicas: each replica of a case is a case of its own scene (a jittered lattice), and
    // case_group names the replica 0 they are samples of (NULL: the case itself).
    R"SQL(
ALTER TABLE cases ADD COLUMN replica INTEGER NOT NULL DEFAULT 0;
ALTER TABLE cases ADD COLUMN case_group TEXT;
)SQL",
};

// RAII BEGIN IMMEDIATE ... COMMIT; rolls back when left by an exception.
class Transaction {
 public:
  explicit Transaction(Store& s) : s_(s) { s_.exec("BEGIN IMMEDIATE"); }
  void commit() {
    s_.exec("COMMIT");
    done_ = true;
  }
  ~Transaction() {
    if (!done_) try { s_.exec("ROLLBACK"); } catch (...) {}
  }

 private:
  Store& s_;
  bool done_ = false;
};

}  // namespace

std::string Cell::str() const {
  switch (kind) {
    case integer: return fmt::format("{}", i);
    case real: return fmt::format("{}", d);
    case text: return s;
    default: return "";
  }
}

std::optional<double> Cell::number() const {
  if (kind == integer) return static_cast<double>(i);
  if (kind == real) return d;
  return std::nullopt;
}

std::string sql_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

std::string column_name(const std::string& key) {
  std::string out;
  for (char c : key) out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return out;
}

Store::Store(const std::string& path) : path_(path) {
  if (const auto dir = std::filesystem::path(path).parent_path(); !dir.empty()) std::filesystem::create_directories(dir);
  if (sqlite3_open(path.c_str(), &db_) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    throw std::runtime_error(fmt::format("{}: cannot open the database: {}", path, msg));
  }
  sqlite3_busy_timeout(db_, 60000);
  exec("PRAGMA journal_mode=WAL");
  exec("PRAGMA synchronous=NORMAL");
  migrate();
}

Store::~Store() { sqlite3_close(db_); }

void Store::exec(const std::string& sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    throw std::runtime_error(fmt::format("{}: sqlite: {}", path_, msg));
  }
}

Table Store::query(const std::string& sql, const std::vector<std::string>& args) {
  Stmt st(db_, sql);
  for (std::size_t i = 0; i < args.size(); ++i)
    sqlite3_bind_text(st.s, static_cast<int>(i + 1), args[i].c_str(), -1, SQLITE_TRANSIENT);
  Table t;
  for (int c = 0; c < sqlite3_column_count(st.s); ++c) t.columns.push_back(sqlite3_column_name(st.s, c));
  while (true) {
    const int rc = sqlite3_step(st.s);
    if (rc == SQLITE_DONE) break;
    if (rc != SQLITE_ROW) throw std::runtime_error(fmt::format("{}: sqlite: {}", path_, sqlite3_errmsg(db_)));
    std::vector<Cell> row;
    for (int c = 0; c < sqlite3_column_count(st.s); ++c) {
      Cell cell;
      switch (sqlite3_column_type(st.s, c)) {
        case SQLITE_INTEGER: cell.kind = Cell::integer; cell.i = sqlite3_column_int64(st.s, c); break;
        case SQLITE_FLOAT: cell.kind = Cell::real; cell.d = sqlite3_column_double(st.s, c); break;
        case SQLITE_NULL: break;
        default:
          cell.kind = Cell::text;
          cell.s = reinterpret_cast<const char*>(sqlite3_column_text(st.s, c));
      }
      row.push_back(std::move(cell));
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

void Store::migrate() {
  Transaction tx(*this);
  int version = static_cast<int>(query("PRAGMA user_version").rows.at(0).at(0).i);
  if (version > schema_version)
    throw std::runtime_error(fmt::format("{}: schema version {} is newer than this study ({})", path_,
                                         version, schema_version));
  for (; version < schema_version; ++version) exec(migrations[version]);
  exec(fmt::format("PRAGMA user_version = {}", schema_version));
  tx.commit();
}

void Store::record_study(const std::string& name, const std::string& description,
                         const std::string& design_path, const std::string& design_text,
                         const std::string& scene_path, const std::string& axes_json,
                         const std::vector<std::pair<CaseRecord, std::string>>& cases) {
  Transaction tx(*this);
  query("INSERT INTO studies(name, description, design_path, design_text, scene_path, axes_json) "
        "VALUES(?1, ?2, ?3, ?4, ?5, ?6) ON CONFLICT(name) DO UPDATE SET description = ?2, "
        "design_path = ?3, design_text = ?4, scene_path = ?5, axes_json = ?6",
        {name, description, design_path, design_text, scene_path, axes_json});
  query("DELETE FROM study_cases WHERE study = ?1", {name});
  std::set<std::string> columns;
  for (const auto& row : query("PRAGMA table_info(cases)").rows) columns.insert(row.at(1).s);
  int ord = 0;
  for (const auto& [c, role] : cases) {
    for (const auto& [key, literal] : c.typed) {
      const std::string col = column_name(key);
      if (columns.insert(col).second) exec(fmt::format("ALTER TABLE cases ADD COLUMN \"{}\"", col));
    }
    query("INSERT INTO cases(id, scene_text, params_json, companion_id, companion_gauge, structure_width_m, "
          "replica, case_group) VALUES(?1, ?2, ?3, NULLIF(?4, ''), NULLIF(?5, ''), CAST(NULLIF(?6, '') AS REAL), "
          "CAST(?7 AS INTEGER), NULLIF(?8, '')) "
          "ON CONFLICT(id) DO UPDATE SET params_json = ?3, replica = CAST(?7 AS INTEGER), case_group = NULLIF(?8, '')",
          {c.id, c.scene_text, c.params_json, c.companion_id, c.companion_gauge,
           c.structure_width_m ? fmt::format("{}", *c.structure_width_m) : "", std::to_string(c.replica),
           c.group == c.id ? "" : c.group});
    for (const auto& [key, literal] : c.typed)
      exec(fmt::format("UPDATE cases SET \"{}\" = {} WHERE id = {}", column_name(key), literal, sql_quote(c.id)));
    query("INSERT OR REPLACE INTO study_cases(study, case_id, ord, role) VALUES(?1, ?2, ?3, ?4)",
          {name, c.id, std::to_string(ord++), role});
  }
  tx.commit();
}

Store::Claim Store::claim(const RunStart& s, bool force, bool retry_failed, std::int64_t& run_id,
                          const FolderEngine& folder) {
  Transaction tx(*this);
  const std::string host = host_name();
  for (const auto& row :
       query("SELECT id, host, pid FROM runs WHERE case_id = ?1 AND status = 'running'", {s.case_id}).rows) {
    if (row[1].s != host || pid_alive(row[2].i)) continue;
    // Left behind by a process that died: its engine lives on or has left its result.
    if (folder.state != FolderEngine::none && folder.run_id == row[0].i) {
      query("UPDATE runs SET pid = ?2 WHERE id = ?1", {row[0].str(), std::to_string(s.pid)});
      run_id = row[0].i;
      tx.commit();
      return Claim::adopted;
    }
    query("UPDATE runs SET status = 'interrupted', finished_at = ?2 WHERE id = ?1", {row[0].str(), now_utc()});
  }
  const Table last = query("SELECT status FROM runs WHERE case_id = ?1 ORDER BY id DESC LIMIT 1", {s.case_id});
  const std::string status = last.rows.empty() ? "" : last.rows[0][0].s;
  if (status == "running" || status == "submitted" || folder.state == FolderEngine::alive) {
    tx.commit();
    return Claim::busy;
  }
  if (!force) {
    const bool done = !query("SELECT 1 FROM runs WHERE case_id = ?1 AND status = 'done'", {s.case_id}).rows.empty();
    if (done || (status == "failed" && !retry_failed)) {
      tx.commit();
      return done ? Claim::done : Claim::failed;
    }
  }
  query("INSERT INTO runs(case_id, study, status, ranks, threads, engine_version, host, pid, launcher, "
        "started_at, out_dir) VALUES(?1, ?2, 'running', ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
        {s.case_id, s.study, std::to_string(s.ranks), std::to_string(s.threads), s.engine_version, host,
         std::to_string(s.pid), s.launcher, now_utc(), s.out_dir});
  run_id = sqlite3_last_insert_rowid(db_);
  tx.commit();
  return Claim::claimed;
}

std::int64_t Store::add_submitted(const RunStart& s) {
  Transaction tx(*this);
  query("INSERT INTO runs(case_id, study, status, ranks, threads, engine_version, host, launcher, job_id, "
        "started_at, out_dir) VALUES(?1, ?2, 'submitted', ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
        {s.case_id, s.study, std::to_string(s.ranks), std::to_string(s.threads), s.engine_version,
         host_name(), s.launcher, s.job_id, now_utc(), s.out_dir});
  const std::int64_t id = sqlite3_last_insert_rowid(db_);
  tx.commit();
  return id;
}

void Store::finish(std::int64_t run_id, const RunOutcome& o) {
  Transaction tx(*this);
  const std::string id = std::to_string(run_id);
  std::string particles, steps;
  for (const Metric& m : o.metrics) {
    if (m.key == "particles" && m.value) particles = fmt::format("{}", static_cast<std::int64_t>(*m.value));
    if (m.key == "steps" && m.value) steps = fmt::format("{}", static_cast<std::int64_t>(*m.value));
  }
  query("UPDATE runs SET status = ?2, exit_code = ?3, wall_time_s = ?4, end_reason = NULLIF(?5, ''), "
        "resolved_scene = NULLIF(?6, ''), stderr_tail = NULLIF(?7, ''), finished_at = ?8, "
        "particles = CAST(NULLIF(?9, '') AS INTEGER), steps = CAST(NULLIF(?10, '') AS INTEGER) "
        "WHERE id = ?1",
        {id, o.status, std::to_string(o.exit_code), fmt::format("{}", o.wall_time_s), o.end_reason,
         o.resolved_scene, o.stderr_tail, now_utc(), particles, steps});
  query("DELETE FROM metrics WHERE run_id = ?1", {id});
  Stmt st(db_, "INSERT INTO metrics(run_id, key, value, text, unit) VALUES(?1, ?2, ?3, ?4, ?5)");
  for (const Metric& m : o.metrics) {
    sqlite3_reset(st.s);
    sqlite3_bind_int64(st.s, 1, run_id);
    sqlite3_bind_text(st.s, 2, m.key.c_str(), -1, SQLITE_TRANSIENT);
    if (m.value) sqlite3_bind_double(st.s, 3, *m.value);
    else sqlite3_bind_null(st.s, 3);
    if (m.value) sqlite3_bind_null(st.s, 4);
    else sqlite3_bind_text(st.s, 4, m.text.c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(st.s, 5, m.unit.c_str(), -1, SQLITE_TRANSIENT);
    if (sqlite3_step(st.s) != SQLITE_DONE)
      throw std::runtime_error(fmt::format("{}: sqlite: {}", path_, sqlite3_errmsg(db_)));
  }
  if (!o.series_path.empty())
    query("INSERT OR REPLACE INTO series(run_id, path) VALUES(?1, ?2)", {id, stored_path(o.series_path)});
  tx.commit();
}

std::string Store::stored_path(const std::string& file) const {
  namespace fs = std::filesystem;
  const fs::path rel = fs::absolute(file).lexically_normal().lexically_relative(fs::absolute(path_).parent_path().lexically_normal());
  return rel.empty() || *rel.begin() == ".." ? file : rel.string();
}

std::string Store::file_of(const std::string& stored) const {
  namespace fs = std::filesystem;
  if (stored.empty() || fs::path(stored).is_absolute()) return stored;
  return (fs::absolute(path_).parent_path() / stored).string();
}

void Store::record_eq34(const std::string& case_id, const std::vector<std::vector<double>>& rows) {
  Transaction tx(*this);
  query("DELETE FROM eq34 WHERE case_id = ?1", {case_id});
  for (const auto& r : rows) {
    std::vector<std::string> args{case_id};
    for (double v : r) args.push_back(std::isfinite(v) ? fmt::format("{}", v) : "");
    args.resize(10);
    query("INSERT INTO eq34(case_id, alpha, density_kgpm3, velocity_mps, depth_m, width_m, beta_deg, "
          "force_n, peak_force_n, ratio) VALUES(?1, CAST(?2 AS REAL), CAST(?3 AS REAL), CAST(?4 AS REAL), "
          "CAST(?5 AS REAL), CAST(?6 AS REAL), CAST(?7 AS REAL), CAST(?8 AS REAL), "
          "CAST(NULLIF(?9, '') AS REAL), CAST(NULLIF(?10, '') AS REAL))",
          args);
  }
  tx.commit();
}

void Store::refresh_view(const std::string& study) {
  Transaction tx(*this);
  const Table st = query("SELECT axes_json FROM studies WHERE name = ?1", {study});
  if (st.rows.empty()) throw std::runtime_error(fmt::format("no study named '{}' in {}", study, path_));
  std::set<std::string> taken{"case_id", "role", "replicas", "replicas_done", "status", "exit_code", "run_wall_s",
                              "run_ranks", "host", "engine_version", "started_at", "stderr_tail"};
  // Two levels: `per` has one row per replica (its latest run and its metrics as columns);
  // the view one row per case, over its replicas. One column per line, so that `.schema
  // v_STUDY` reads as a list.
  std::string per = "sc.ord AS ord,\n    sc.role AS role,\n    COALESCE(c.case_group, c.id) AS grp,\n    "
                    "r.status AS status,\n    r.exit_code AS exit_code,\n    r.wall_time_s AS wall_time_s,\n    "
                    "r.ranks AS ranks,\n    r.host AS host,\n    r.engine_version AS engine_version,\n    "
                    "r.started_at AS started_at";
  std::string cols = "g.id AS case_id,\n  MIN(p.role) AS role";
  // Typed parameter columns: every cases column beyond the fixed ones that this study sets.
  const Table info = query("PRAGMA table_info(cases)");
  for (const auto& row : info.rows) {
    const std::string& c = row.at(1).s;
    if (c == "id" || c == "scene_text" || c == "params_json" || c == "companion_id" || c == "companion_gauge" ||
        c == "structure_width_m" || c == "replica" || c == "case_group")
      continue;
    if (st.rows[0][0].s.find(fmt::format("\"{}\"", c)) == std::string::npos) continue;
    if (taken.insert(c).second) cols += fmt::format(",\n  g.\"{}\" AS \"{}\"", c, c);
  }
  // The status of a case: that of replica 0 until every replica is done.
  cols += ",\n  COUNT(*) AS replicas,\n  SUM(p.status = 'done') AS replicas_done,\n  "
          "CASE WHEN SUM(p.status = 'done') = COUNT(*) THEN 'done' "
          "ELSE MAX(CASE WHEN p.grp = p.id THEN p.status END) END AS status,\n  "
          "MAX(CASE WHEN p.grp = p.id THEN p.exit_code END) AS exit_code,\n  "
          "AVG(CASE WHEN p.status = 'done' THEN p.wall_time_s END) AS run_wall_s,\n  "
          "MAX(p.ranks) AS run_ranks,\n  MAX(p.host) AS host,\n  MAX(p.engine_version) AS engine_version,\n  "
          "MIN(p.started_at) AS started_at";
  per = "sc.case_id AS id,\n    " + per;
  const Table keys = query(
      "SELECT m.key, COUNT(m.value) FROM metrics m JOIN runs r ON r.id = m.run_id "
      "JOIN study_cases sc ON sc.case_id = r.case_id WHERE sc.study = ?1 GROUP BY m.key ORDER BY m.key",
      {study});
  int n = 0;
  for (const auto& row : keys.rows) {
    const std::string col = column_name(row[0].s);
    if (!taken.insert(col).second) continue;
    const bool numeric = row[1].i > 0;
    per += fmt::format(",\n    MAX(CASE WHEN m.key = {} THEN {} END) AS m{}", sql_quote(row[0].s),
                       numeric ? "m.value" : "m.text", n);
    const std::string done = fmt::format("CASE WHEN p.status = 'done' THEN p.m{} END", n);
    if (numeric && taken.insert(col + "_min").second && taken.insert(col + "_max").second)
      cols += fmt::format(",\n  AVG({0}) AS \"{1}\",\n  MIN({0}) AS \"{1}_min\",\n  MAX({0}) AS \"{1}_max\"", done, col);
    else
      cols += fmt::format(",\n  MIN(CASE WHEN p.grp = p.id THEN p.m{} END) AS \"{}\"", n, col);
    ++n;
  }
  for (const char* e : {"force_n", "ratio"})
    for (const char* which : {"MIN", "MAX"}) {
      const std::string name = fmt::format("eq34_{}_{}", e, std::string(which) == "MIN" ? "alpha_min" : "alpha_max");
      per += fmt::format(",\n    (SELECT e.{} FROM eq34 e WHERE e.case_id = sc.case_id ORDER BY e.alpha {} LIMIT 1) AS \"{}\"",
                         e, std::string(which) == "MIN" ? "ASC" : "DESC", name);
      cols += fmt::format(",\n  AVG(CASE WHEN p.status = 'done' THEN p.\"{0}\" END) AS \"{0}\"", name);
    }
  // Eq. 34 read backwards: the alpha the case's single-structure peak load implies,
  // F / (rho v^2 sin(beta) h w) = ratio x alpha for any of the band's rows.
  per += ",\n    (SELECT e.ratio * e.alpha FROM eq34 e WHERE e.case_id = sc.case_id ORDER BY e.alpha LIMIT 1) AS "
         "\"eq34_alpha_implied\"";
  cols += ",\n  AVG(CASE WHEN p.status = 'done' THEN p.\"eq34_alpha_implied\" END) AS \"eq34_alpha_implied\"";
  const std::string view = "v_" + column_name(study);
  exec(fmt::format("DROP VIEW IF EXISTS \"{}\"", view));
  exec(fmt::format(
      "CREATE VIEW \"{}\" AS WITH per AS (SELECT\n    {}\n  FROM study_cases sc JOIN cases c ON c.id = sc.case_id\n  "
      "LEFT JOIN runs r ON r.id = (SELECT MAX(id) FROM runs WHERE case_id = sc.case_id)\n  "
      "LEFT JOIN metrics m ON m.run_id = r.id\n  WHERE sc.study = {} GROUP BY sc.case_id)\nSELECT\n  {}\n"
      "FROM per p JOIN cases g ON g.id = p.grp\nGROUP BY p.grp ORDER BY MIN(p.ord)",
      view, per, sql_quote(study), cols));
  tx.commit();
}

std::string format_table(const Table& t) {
  std::vector<std::size_t> w(t.columns.size());
  for (std::size_t c = 0; c < t.columns.size(); ++c) w[c] = t.columns[c].size();
  for (const auto& r : t.rows)
    for (std::size_t c = 0; c < r.size(); ++c) w[c] = std::max(w[c], r[c].str().size());
  std::string out;
  const auto line = [&](const std::vector<std::string>& cells) {
    std::string l;
    for (std::size_t c = 0; c < cells.size(); ++c) l += fmt::format("{}{:<{}}", c ? "  " : "", cells[c], w[c]);
    while (!l.empty() && l.back() == ' ') l.pop_back();
    out += l + "\n";
  };
  line(t.columns);
  std::vector<std::string> rule;
  for (std::size_t c = 0; c < w.size(); ++c) rule.push_back(std::string(w[c], '-'));
  line(rule);
  for (const auto& r : t.rows) {
    std::vector<std::string> cells;
    for (const auto& cell : r) cells.push_back(cell.str());
    line(cells);
  }
  return out;
}

std::string format_csv(const Table& t) {
  const auto field = [](const std::string& s) {
    if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  };
  std::string out;
  for (std::size_t c = 0; c < t.columns.size(); ++c) out += (c ? "," : "") + field(t.columns[c]);
  out += "\n";
  for (const auto& r : t.rows) {
    for (std::size_t c = 0; c < r.size(); ++c) out += (c ? "," : "") + field(r[c].str());
    out += "\n";
  }
  return out;
}

std::string format_json(const Table& t) {
  const auto str = [](const std::string& s) {
    std::string q = "\"";
    for (char c : s) {
      if (c == '"' || c == '\\') q += '\\', q += c;
      else if (c == '\n') q += "\\n";
      else if (static_cast<unsigned char>(c) < 0x20) q += fmt::format("\\u{:04x}", c);
      else q += c;
    }
    return q + "\"";
  };
  std::string out = "[";
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    out += r ? ",\n " : "\n ";
    out += "{";
    for (std::size_t c = 0; c < t.columns.size(); ++c) {
      const Cell& cell = t.rows[r][c];
      std::string v;
      if (cell.kind == Cell::null) v = "null";
      else if (cell.kind == Cell::text) v = str(cell.s);
      else if (cell.kind == Cell::real && !std::isfinite(cell.d)) v = "null";
      else v = cell.str();
      out += fmt::format("{}{}: {}", c ? ", " : "", str(t.columns[c]), v);
    }
    out += "}";
  }
  return out + (t.rows.empty() ? "]\n" : "\n]\n");
}

}  // namespace study
