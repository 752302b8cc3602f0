#include "study.hpp"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "engine_lock.hpp"
#include "error.hpp"
#include "keys.hpp"
#include "rules.hpp"

namespace study {
namespace {

std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return "";
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_file(const std::filesystem::path& p, const std::string& text) {
  std::filesystem::create_directories(p.parent_path());
  const std::filesystem::path tmp = p.string() + fmt::format(".tmp{}", getpid());
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out) throw std::runtime_error(fmt::format("cannot write {}", p.string()));
  }
  std::filesystem::rename(tmp, p);
}

std::string capture(const std::string& cmd) {
  std::string out;
  if (FILE* f = popen(cmd.c_str(), "r")) {
    char buf[4096];
    std::size_t n;
    while ((n = fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
    pclose(f);
  }
  return out;
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string tail_lines(const std::string& text, std::size_t lines, std::size_t max_chars) {
  std::size_t pos = text.size();
  if (pos > 0 && text[pos - 1] == '\n') --pos;
  for (std::size_t n = 0; n < lines && pos > 0; ++n) {
    const std::size_t nl = text.rfind('\n', pos - 1);
    pos = nl == std::string::npos ? 0 : nl;
  }
  std::string t = text.substr(pos == 0 ? 0 : pos + 1);
  if (t.size() > max_chars) t = t.substr(t.size() - max_chars);
  return t;
}

std::string unit_of(const std::string& key) {
  static const std::pair<const char*, const char*> units[] = {
      {"_m3ps", "m3/s"}, {"_m3", "m3"}, {"_mps", "m/s"}, {"_m", "m"}, {"_s", "s"},
      {"_kg", "kg"},     {"_j", "J"},   {"_n", "N"},     {"_pa", "Pa"}};
  for (const auto& [suffix, unit] : units)
    if (key.ends_with(suffix)) return unit;
  return "";
}

void flatten(const toml::table& t, const std::string& prefix, std::vector<Metric>& out) {
  for (auto&& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const toml::table* sub = v.as_table()) {
      flatten(*sub, key, out);
      continue;
    }
    Metric m{key, as_number(&v), "", unit_of(key)};
    if (!m.value) {
      if (auto s = v.value<std::string>()) m.text = *s;
      else if (auto b = v.value<bool>()) m.value = *b ? 1.0 : 0.0;
      else m.text = format_value(v);
    }
    out.push_back(std::move(m));
  }
}

std::string sql_literal(const toml::node& v) {
  if (const auto d = as_number(&v)) return fmt::format("{}", *d);
  if (const auto s = v.value_exact<std::string>()) return sql_quote(*s);
  if (const auto b = v.value_exact<bool>()) return *b ? "1" : "0";
  return sql_quote(format_value(v));
}

std::string axes_json(const Design& d) {
  std::string out = "[";
  const auto keys = d.axis_keys();
  for (std::size_t i = 0; i < keys.size(); ++i) out += fmt::format("{}\"{}\"", i ? ", " : "", column_name(keys[i]));
  return out + "]";
}

unsigned cores() { return std::max(1u, std::thread::hardware_concurrency()); }

std::vector<std::string> mpi_prefix(const Tools& t, int ranks, bool oversubscribe) {
  std::vector<std::string> a{t.mpirun, "-np", std::to_string(ranks), "--bind-to", "none"};
  if (geteuid() == 0) a.push_back("--allow-run-as-root");
  if (oversubscribe || ranks > static_cast<int>(cores())) a.push_back("--oversubscribe");
  return a;
}

CaseRecord record_of(const PlannedCase& c) {
  CaseRecord r;
  r.id = c.id;
  r.scene_text = c.canonical;
  r.params_json = c.params_json;
  for (const auto& p : c.params) r.typed.emplace_back(p.key, sql_literal(p.value()));
  r.companion_id = c.companion_id;
  r.companion_gauge = c.companion_gauge;
  r.structure_width_m = c.structure_width_m;
  r.replica = c.replica;
  r.group = c.group;
  return r;
}

void record(Store& store, const Design& d, const std::vector<PlannedCase>& cases) {
  std::vector<std::pair<CaseRecord, std::string>> rows;
  for (const auto& c : cases) rows.emplace_back(record_of(c), c.role);
  // absolute, so that a report names the design and its scenes from their designs/ folder on
  // whatever folder `study run` was started in
  auto absolute = [](const std::filesystem::path& p) { return std::filesystem::absolute(p).lexically_normal().string(); };
  std::string scenes;
  for (const auto& p : d.scene_paths) scenes += (scenes.empty() ? "" : ", ") + absolute(p);
  store.record_study(d.name, d.description, absolute(d.source), d.text, scenes, axes_json(d), rows);
}

// sph check's answer for one case: model, particle count and estimated time.
struct CheckInfo {
  std::string model = "?", particles = "?", time = "?";
  double material = NAN, boundary = NAN, steps = NAN, seconds = NAN;  // parsed from the same lines
  std::vector<std::string> slots;  // sph check's slots under 3 dx across a row of baffles
};

std::string format_hms(double s) {
  const long t = std::lround(s);
  if (t >= 86400) return fmt::format("{}d {:02}:{:02}:{:02}", t / 86400, (t / 3600) % 24, (t / 60) % 60, t % 60);
  return fmt::format("{}:{:02}:{:02}", t / 3600, (t / 60) % 60, t % 60);
}

// "~1:28 on 2 cores ..." or "~2:03:15 ..." -> seconds; NAN otherwise.
double parse_duration(const std::string& text) {
  std::string t = text.starts_with("~") ? text.substr(1) : text;
  t = t.substr(0, t.find(' '));
  double total = 0;
  int parts = 0;
  std::istringstream in(t);
  std::string part;
  while (std::getline(in, part, ':')) {
    if (part.empty() || !std::all_of(part.begin(), part.end(), [](char c) { return c >= '0' && c <= '9'; })) return NAN;
    total = 60 * total + std::stod(part);
    ++parts;
  }
  return parts >= 2 ? total : NAN;
}

CheckInfo sph_check(const Tools& tools, const std::string& canonical, const std::string& id) {
  char path[] = "/tmp/study-check-XXXXXX";
  const int fd = mkstemp(path);
  if (fd < 0) return {};
  close(fd);
  write_file(path, canonical);
  const std::string out = capture(fmt::format("{} check {} 2>&1", shell_quote(tools.sph), shell_quote(path)));
  std::filesystem::remove(path);
  CheckInfo info;
  std::istringstream in(out);
  std::string line;
  const auto value = [](const std::string& l) {  // sph check pads its labels to 17 columns
    const auto p = l.size() > 17 ? l.find_first_not_of(' ', 16) : std::string::npos;
    return p == std::string::npos ? std::string() : l.substr(p);
  };
  while (std::getline(in, line)) {
    if (line.starts_with("model ")) info.model = value(line);
    if (line.starts_with("particles ")) info.particles = value(line);
    if (line.starts_with("run time ")) info.time = value(line);
    if (line.starts_with("steps ")) std::sscanf(value(line).c_str(), "%lf", &info.steps);
    if (line.starts_with("slot ")) info.slots.push_back(value(line));
  }
  std::sscanf(info.particles.c_str(), "%lf material, %lf boundary", &info.material, &info.boundary);
  info.seconds = parse_duration(info.time);
  if (info.model == "?") info.model = "sph check failed (" + id + "): " + tail_lines(out, 1, 120);
  return info;
}

}  // namespace

std::filesystem::path case_dir(const std::filesystem::path& db, const std::string& study, const std::string& id) {
  return std::filesystem::absolute(db).parent_path() / study / id;
}

std::vector<PlannedCase> plan(const Design& design, const Resolver& resolve) {
  std::vector<PlannedCase> companions, cases;
  std::set<std::string> seen;
  for (std::size_t scene_index = 0; scene_index < design.scene_paths.size(); ++scene_index) {
    Design d = design;
    d.scene_path = design.scene_paths[scene_index];
    const std::string base_text = read_file(d.scene_path);
    if (base_text.empty() && !std::filesystem::is_regular_file(d.scene_path))
      fail(d.source, "study.scene", fmt::format("\"{}\"", d.scene_path.string()), "a readable scene file");
    toml::table base;
    try {
      base = toml::parse(base_text, d.scene_path.string());
    } catch (const toml::parse_error& e) {
      throw DesignError(fmt::format("{}: expected valid TOML ({})", d.scene_path.string(), e.description()));
    }
    // Expand on the resolved base (every key, defaults included). A base the engine refuses
    // still has its design checked against the keys it writes, so that design errors come
    // first; then the engine's error is raised.
    std::optional<DesignError> base_error;
    try {
      base = resolve(canonical_toml(base), d.scene_path.string());
    } catch (const DesignError& e) {
      base_error = e;
    }
    std::vector<CaseSpec> specs = expand(d, base);
    if (base_error) throw *base_error;
    if (design.scene_paths.size() > 1)  // the `scene` axis comes first
      for (CaseSpec& s : specs) {
        CaseSpec::Param p{"scene", {}};
        p.holder.push_back(design.scene_names[scene_index]);
        s.params.insert(s.params.begin(), std::move(p));
      }

    // Replica 0 is the case's own scene (its lattice unperturbed, its id that of a design
    // without [replicas]); replica k > 0 is the same scene with its lattice jittered by seed k.
    std::vector<CaseSpec> replicas;
    std::vector<int> replica_of;
    for (const CaseSpec& s : specs)
      for (int k = 0; k < design.replicas; ++k) {
        replicas.push_back(s);
        replica_of.push_back(k);
        if (k == 0) continue;
        toml::table* res = replicas.back().scene["resolution"].as_table();
        if (!res) {
          replicas.back().scene.insert("resolution", toml::table{});
          res = replicas.back().scene["resolution"].as_table();
        }
        res->insert_or_assign("jitter", design.replica_jitter);
        res->insert_or_assign("seed", static_cast<std::int64_t>(k));
      }
    specs = std::move(replicas);
    std::string group, companion_group;  // the ids of replica 0 of the case and of its companion

    for (std::size_t i = 0; i < specs.size(); ++i) {
      const CaseSpec& s = specs[i];
      const int replica = replica_of[i];
      const std::string source = fmt::format("{} (case {}{}: {})", d.source, i / design.replicas + 1,
                                             replica ? fmt::format(", replica {}", replica) : "", s.params_json());
      PlannedCase c;
      c.role = "case";
      c.replica = replica;
      c.canonical = canonical_toml(resolve(canonical_toml(s.scene), source));
      c.id = case_id(c.canonical);
      c.params = s.params;
      c.params_json = s.params_json();
      if (replica == 0) group = c.id;
      c.group = group;
      if (!d.eq34_alpha.empty()) {
        std::string gauge;
        if (const auto comp = companion_scene(s.scene, gauge)) {
          PlannedCase p;
          p.role = "companion";
          p.canonical = canonical_toml(resolve(canonical_toml(*comp), source + " companion"));
          p.id = case_id(p.canonical);
          p.replica = replica;
          if (replica == 0) companion_group = p.id;
          p.group = companion_group;
          // The companion shares the case's non-structure parameters (not the scene: the
          // companions of several scenes are often one case).
          for (const auto& param : s.params)
            if (!param.key.starts_with("baffles") && !param.key.starts_with("check_dams") &&
                !param.key.starts_with("rules.") && param.key != "scene")
              p.params.push_back(param);
          CaseSpec tmp;
          tmp.params = p.params;
          p.params_json = tmp.params_json();
          c.companion_id = p.id;
          c.companion_gauge = gauge;
          c.structure_width_m = structure_width(s.scene);
          if (seen.insert(p.id).second) companions.push_back(std::move(p));
        }
      }
      if (seen.insert(c.id).second) cases.push_back(std::move(c));
    }
  }
  // Run order: replica by replica, each replica's companions before its cases. A study cut
  // short then holds every case once before it holds the spread of any.
  companions.insert(companions.end(), std::make_move_iterator(cases.begin()), std::make_move_iterator(cases.end()));
  std::stable_sort(companions.begin(), companions.end(),
                   [](const PlannedCase& a, const PlannedCase& b) { return a.replica < b.replica; });
  return companions;
}

RunOutcome read_outcome(const std::filesystem::path& dir, int exit_code, double wall_s, bool timed_out) {
  RunOutcome o;
  o.exit_code = exit_code;
  o.wall_time_s = wall_s;
  o.stderr_tail = tail_lines(read_file(dir / "stderr.txt"), 20, 4000);
  o.resolved_scene = read_file(dir / "resolved.toml");
  const std::string summary = read_file(dir / "summary.toml");
  if (!summary.empty()) {
    try {
      flatten(toml::parse(summary, (dir / "summary.toml").string()), "", o.metrics);
    } catch (const toml::parse_error& e) {
      o.stderr_tail += fmt::format("\nstudy: summary.toml unreadable: {}", e.description());
    }
  }
  for (const Metric& m : o.metrics)
    if (m.key == "end_reason") o.end_reason = m.text;
  if (std::filesystem::exists(dir / "series.h5")) o.series_path = (dir / "series.h5").string();
  if (timed_out) o.end_reason = "timeout";
  else if (o.end_reason.empty()) o.end_reason = exit_code == 0 ? "no summary" : fmt::format("exit {}", exit_code);
  // A run stopped by a signal (SIGTERM: sph wrote checkpoint.h5 and exit 4, SIGINT or SIGHUP:
  // "interrupted", or mpirun's own code) has no metrics: it is failed whatever the launcher returned.
  const bool ok = exit_code == 0 && !timed_out && !summary.empty() && o.end_reason != "unstable" &&
                  o.end_reason != "terminated" && o.end_reason != "interrupted" && o.end_reason != "no summary";
  o.status = ok ? "done" : "failed";
  return o;
}

// What `sph --version` says after "sph " (the project's version and its git describe), as
// the runs record it.
std::string engine_version(const Tools& t) {
  std::string v = capture(fmt::format("{} --version 2>/dev/null", shell_quote(t.sph)));
  while (!v.empty() && (v.back() == '\n' || v.back() == ' ')) v.pop_back();
  if (v.starts_with("sph ")) v.erase(0, 4);
  return v.empty() ? "unknown" : v;
}

std::string study_version(const Tools& t) {
  std::string v = capture(fmt::format("git -C {} describe --always --dirty --tags 2>/dev/null", shell_quote(t.source_dir)));
  while (!v.empty() && (v.back() == '\n' || v.back() == ' ')) v.pop_back();
  return v.empty() ? "unknown" : v;
}

void update_eq34(Store& store, const std::string& study, const std::vector<double>& alpha, double beta) {
  if (alpha.empty()) return;
  const Table cases = store.query(
      "SELECT c.id, c.companion_id, c.companion_gauge, c.structure_width_m, c.scene_text FROM study_cases sc "
      "JOIN cases c ON c.id = sc.case_id WHERE sc.study = ?1 AND c.companion_id IS NOT NULL ORDER BY sc.ord",
      {study});
  const auto metric = [&](const std::string& case_id, const std::string& like) -> std::optional<double> {
    const Table t = store.query(
        "SELECT MAX(m.value) FROM metrics m WHERE m.run_id = (SELECT MAX(id) FROM runs WHERE case_id = ?1 AND "
        "status = 'done') AND m.key LIKE ?2",
        {case_id, like});
    return t.rows.empty() ? std::nullopt : t.rows[0][0].number();
  };
  for (const auto& row : cases.rows) {
    const std::string id = row[0].s, comp = row[1].s, gauge = row[2].s;
    const auto v = metric(comp, fmt::format("gauge.{}.front_velocity_mps", gauge));
    const auto h = metric(comp, fmt::format("gauge.{}.max_depth_m", gauge));
    const auto w = row[3].number();
    const toml::table scene = toml::parse(row[4].s);
    const auto rho = as_number(scene.at_path("material.density").node());
    if (!v || !h || !w || !rho) continue;
    // One structure's load (a baffle, a dam), not a row's total: w is one structure's width.
    std::map<std::string, double> forces;
    for (const auto& r : store.query("SELECT m.key, m.value FROM metrics m WHERE m.run_id = (SELECT MAX(id) FROM runs "
                                     "WHERE case_id = ?1 AND status = 'done') AND m.key LIKE 'structure.%.peak_force_n'",
                                     {id}).rows)
      if (const auto x = r[1].number()) forces[r[0].s] = *x;
    const auto peak = single_structure_peak_force(forces);
    std::vector<std::vector<double>> rows;
    for (double a : alpha) {
      const double f = eq34_force(a, *rho, *v, beta, *h, *w);
      rows.push_back({a, *rho, *v, *h, *w, beta, f, peak ? *peak : NAN, peak ? *peak / f : NAN});
    }
    store.record_eq34(id, rows);
  }
}

namespace {

// The run's shape: the design's [run] table with the command line's overrides, checked.
struct Shape {
  int jobs = 1, ranks = 1, threads = 0;
};

Shape shape_of(const Design& d, const RunOptions& o) {
  const Shape s{o.jobs > 0 ? o.jobs : d.jobs, o.ranks > 0 ? o.ranks : d.ranks, o.threads > 0 ? o.threads : d.threads};
  if (o.launcher != "local" && o.launcher != "slurm")
    fail("study run", "--launcher", o.launcher, "local or slurm");
  if (o.launcher == "local" && !o.dry_run && s.jobs * s.ranks > static_cast<int>(cores()) && !o.oversubscribe)
    fail("study run", "--jobs x --ranks", fmt::format("{} x {} = {}", s.jobs, s.ranks, s.jobs * s.ranks),
         fmt::format("at most the {} cores of this machine (or --oversubscribe)", cores()));
  return s;
}

// `text` wrapped to `width` columns, every line after the first indented by `indent`.
std::string wrap(const std::string& text, std::size_t width, std::size_t indent) {
  std::string out, line;
  std::istringstream words(text);
  for (std::string w; words >> w;) {
    if (!line.empty() && line.size() + 1 + w.size() > width) {
      out += line + "\n";
      line = std::string(indent, ' ');
    }
    line += (line.empty() || line.size() == indent ? "" : " ") + w;
  }
  return out + line + "\n";
}

// --dry-run: every case with sph check's model, particles and time, and their sum. The table
// holds the model's kind; its reason, and the rate behind the times, are printed once per model.
int print_dry_run(const Design& d, const std::vector<PlannedCase>& cases, const Shape& shape, const Tools& tools) {
  Table t;
  t.columns = {"case", "role"};
  if (d.replicas > 1) t.columns.push_back("replica");
  for (const auto& k : d.axis_keys()) t.columns.push_back(k);
  for (const char* c : {"model", "material", "boundary", "time"}) t.columns.push_back(c);
  double material = 0, boundary = 0, particle_steps = 0, seconds = 0;
  std::size_t unknown = 0, at_rest = 0;
  std::vector<std::string> models;  // "kind: reason (rate)", in order of first use
  std::vector<std::pair<std::string, int>> slots;  // sph check's narrow slots, and how many cases have each
  for (const auto& c : cases) {
    std::vector<Cell> row;
    const auto text = [](std::string s) { Cell x; x.kind = Cell::text; x.s = std::move(s); return x; };
    row.push_back(text(c.id));
    row.push_back(text(c.role));
    if (d.replicas > 1) row.push_back(text(std::to_string(c.replica)));
    for (const auto& k : d.axis_keys()) {
      std::string v;
      for (const auto& p : c.params)
        if (p.key == k) v = format_value(p.value());
      row.push_back(text(v));
    }
    const CheckInfo info = sph_check(tools, c.canonical, c.id);
    const auto colon = info.model.find(": ");
    const std::string kind = colon == std::string::npos ? info.model : info.model.substr(0, colon);
    // "~0:40 on 2 cores (at 0.35 M particle-steps/s), less if ...": the time, and its rate
    const std::string time = info.time.substr(0, info.time.find(' '));
    const auto open = info.time.find("(at "), close = info.time.find(')', open);
    const std::string rate = open == std::string::npos || close == std::string::npos ? "" : info.time.substr(open + 4, close - open - 4);
    const bool rests = info.time.find("comes to rest") != std::string::npos;  // sph check's wording
    std::string model = info.model + (rate.empty() ? "" : fmt::format(" (estimated at {} on 2 cores)", rate));
    if (std::find(models.begin(), models.end(), model) == models.end()) models.push_back(model);
    for (const auto& slot : info.slots) {
      const auto seen = std::find_if(slots.begin(), slots.end(), [&](const auto& e) { return e.first == slot; });
      if (seen == slots.end()) slots.emplace_back(slot, 1);
      else ++seen->second;
    }
    row.push_back(text(kind));
    row.push_back(text(std::isfinite(info.material) ? fmt::format("{:.0f}", info.material) : "?"));
    row.push_back(text(std::isfinite(info.boundary) ? fmt::format("{:.0f}", info.boundary) : "?"));
    row.push_back(text(time + (rests ? " *" : "")));
    t.rows.push_back(std::move(row));
    if (rests) ++at_rest;
    if (std::isfinite(info.material) && std::isfinite(info.boundary) && std::isfinite(info.steps) && std::isfinite(info.seconds)) {
      material += info.material;
      boundary += info.boundary;
      particle_steps += info.material * info.steps;
      seconds += info.seconds;
    } else {
      ++unknown;
    }
  }
  std::cout << fmt::format("study {}: {} cases ({} with Eq. 34 companions), {} ranks each\n", d.name,
                           cases.size(),
                           std::count_if(cases.begin(), cases.end(), [](auto& c) { return c.role == "companion"; }),
                           shape.ranks)
            << format_table(t);
  std::cout << "\nmodels (sph check):\n";
  for (const auto& m : models) std::cout << wrap("- " + m, 120, 2);
  if (!slots.empty()) std::cout << "\nslots (sph check):\n";
  for (const auto& [slot, n] : slots) std::cout << wrap(fmt::format("- {} ({} case{})", slot, n, n == 1 ? "" : "s"), 120, 2);
  std::cout << "time: sph check's estimate to end_time on 2 cores";
  if (at_rest) std::cout << "; * less if the flow comes to rest first";
  std::cout << "\n";
  // The cost: sph check's estimates summed (its rates were measured on 2 cores of this machine).
  std::cout << fmt::format("total: {:.0f} material + {:.0f} boundary particles, {:.3g} material particle-steps;\n"
                           "  about {} on 2 cores, {:.3g} core-hours at sph check's rates{}\n",
                           material, boundary, particle_steps, format_hms(seconds), 2 * seconds / 3600,
                           unknown ? fmt::format(" ({} cases sph check could not estimate)", unknown) : "");
  if (at_rest)
    std::cout << fmt::format("  an upper bound: {} of the {} cases stop when the flow comes to rest, which may be well "
                             "before their end_time\n", at_rest, cases.size());
  return 0;
}

// What the database and the case folders hold of a study's runs: the start row of a run, whether
// a case goes on from its checkpoint, and a case folder made ready for sph.
class Book {
 public:
  Book(Store& store, const Design& d, const RunOptions& o, const Shape& shape, std::string version)
      : store_(store), d_(d), o_(o), shape_(shape), version_(std::move(version)) {}

  Store& store() { return store_; }
  std::filesystem::path dir(const PlannedCase& c) const { return case_dir(o_.db, d_.name, c.id); }

  RunStart start_of(const PlannedCase& c, const std::string& launcher) const {
    RunStart s;
    s.case_id = c.id;
    s.study = d_.name;
    s.host = "";
    s.engine_version = version_;
    s.launcher = launcher;
    s.out_dir = dir(c).string();
    s.ranks = shape_.ranks;
    s.threads = shape_.threads;
    s.pid = getpid();
    return s;
  }

  // A case stopped on its way (SIGTERM, as Slurm sends at the time limit; the design's timeout;
  // Ctrl-C) has sph's checkpoint.h5 in its folder, and goes on from it. Any other case starts
  // at t = 0 and loses a stale checkpoint: one left by an unstable run would only blow up
  // again. --force always starts afresh.
  bool resumes(const PlannedCase& c) {
    if (o_.force) return false;
    const Table last =
        store_.query("SELECT status, end_reason FROM runs WHERE case_id = ?1 ORDER BY id DESC LIMIT 1", {c.id});
    if (last.rows.empty()) return false;
    // 'running' here is a run whose process died (the claim marks it interrupted) or one still
    // going (the claim refuses the case).
    const std::string status = last.rows[0][0].s, why = last.rows[0][1].s;
    return (status == "interrupted" || status == "running" || why == "terminated" || why == "interrupted" ||
            why == "timeout") &&
           std::filesystem::exists(dir(c) / "checkpoint.h5");
  }

  // The case folder with scene.toml written and the previous run's outputs removed.
  std::filesystem::path prepare(const PlannedCase& c, bool resume) {
    const auto d = dir(c);
    std::filesystem::create_directories(d);
    for (const char* stale : {"summary.toml", "resolved.toml", "slurm.done", "checkpoint.h5.tmp", done_file})
      std::filesystem::remove(d / stale);
    if (!resume) std::filesystem::remove(d / "checkpoint.h5");
    write_file(d / "scene.toml", c.canonical);
    return d;
  }

 private:
  Store& store_;
  const Design& d_;
  const RunOptions& o_;
  Shape shape_;
  std::string version_;
};

// One Slurm array task per pending case; `study collect` ingests what they leave behind.
int run_slurm(const Design& d, const RunOptions& o, const Tools& tools, const Shape& shape,
              const std::vector<PlannedCase>& cases, Book& book) {
  Store& store = book.store();
  std::vector<const PlannedCase*> pending;
  for (const auto& c : cases) {
    const Table last = store.query("SELECT status FROM runs WHERE case_id = ?1 ORDER BY id DESC LIMIT 1", {c.id});
    const std::string st = last.rows.empty() ? "" : last.rows[0][0].s;
    if (st == "running" || st == "submitted") continue;
    if (!o.force && (st == "done" || (st == "failed" && !o.retry_failed))) continue;
    if (!o.force && !store.query("SELECT 1 FROM runs WHERE case_id = ?1 AND status = 'done'", {c.id}).rows.empty())
      continue;
    pending.push_back(&c);
  }
  if (pending.empty()) {
    std::cout << fmt::format("study {}: nothing to submit ({} cases done or in flight)\n", d.name, cases.size());
    return 0;
  }
  const auto sdir = std::filesystem::absolute(o.db).parent_path() / d.name / "slurm";
  std::string list;
  for (const auto* c : pending) list += book.prepare(*c, book.resumes(*c)).string() + "\n";
  write_file(sdir / "cases.txt", list);
  std::string script = fmt::format(
      "#!/bin/bash\n"
      "# study {}: one array task per pending case; written by `study run --launcher slurm`.\n"
      "#SBATCH --job-name=study-{}\n#SBATCH --array=0-{}\n#SBATCH --ntasks={}\n"
      "#SBATCH --output={}/task-%a.out\n"
      "# SIGTERM to sph 120 s before the time limit: it writes its checkpoint and stops (exit 4);\n"
      "# `study collect` records the case as terminated, `study run --retry-failed` goes on from it.\n"
      "#SBATCH --signal=TERM@120\n",
      d.name, d.name, pending.size() - 1, shape.ranks, sdir.string());
  if (shape.threads > 0) script += fmt::format("#SBATCH --cpus-per-task={}\n", shape.threads);
  script += fmt::format(
      "DIR=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {})\n"
      "# A SIGTERM to this script (scancel --full; the time limit itself) waits for srun, so that\n"
      "# slurm.done is written.\n"
      "trap 'echo \"array.sh: SIGTERM\" >&2' TERM\n"
      "START=$(date +%s.%N)\n"
      "# A case stopped on its way goes on from its checkpoint (study run keeps it only then).\n"
      "if [ -f \"$DIR/checkpoint.h5\" ]; then FROM=(--restart \"$DIR/checkpoint.h5\"); else FROM=(\"$DIR/scene.toml\" --overwrite); fi\n"
      "srun --ntasks={} {} run \"${{FROM[@]}}\" --out \"$DIR\"{} > \"$DIR/stdout.txt\" 2> \"$DIR/stderr.txt\"\n"
      "CODE=$?\n"
      "END=$(date +%s.%N)\n"
      "echo \"$CODE $(echo \"$END - $START\" | bc -l)\" > \"$DIR/slurm.done.tmp\" && mv \"$DIR/slurm.done.tmp\" \"$DIR/slurm.done\"\n",
      shell_quote((sdir / "cases.txt").string()), shape.ranks, shell_quote(tools.sph),
      shape.threads > 0 ? fmt::format(" --threads {}", shape.threads) : "");
  write_file(sdir / "array.sh", script);
  std::filesystem::permissions(sdir / "array.sh", std::filesystem::perms::owner_exec, std::filesystem::perm_options::add);
  std::string job = "";
  if (o.submit) {
    job = capture(fmt::format("sbatch --parsable {} 2>&1", shell_quote((sdir / "array.sh").string())));
    while (!job.empty() && (job.back() == '\n' || job.back() == ' ')) job.pop_back();
    if (job.empty() || !std::all_of(job.begin(), job.end(), [](char ch) { return std::isdigit(static_cast<unsigned char>(ch)) || ch == ';'; })) {
      std::cerr << fmt::format("study: sbatch failed: {}\n", job);
      return 1;
    }
  }
  for (std::size_t i = 0; i < pending.size(); ++i) {
    RunStart s = book.start_of(*pending[i], "slurm");
    s.job_id = job.empty() ? "" : fmt::format("{}_{}", job, i);
    store.add_submitted(s);
  }
  std::cout << fmt::format("study {}: {} cases {} as {} (script {})\n", d.name, pending.size(),
                           job.empty() ? "written" : "submitted", job.empty() ? "-" : "job " + job,
                           (sdir / "array.sh").string());
  return 0;
}

// The argv of one local case: mpirun, sph run from the scene or the checkpoint, into its folder.
std::vector<std::string> sph_argv(const Tools& tools, const Shape& shape, bool oversubscribe,
                                  const std::filesystem::path& dir, bool resume) {
  std::vector<std::string> argv = mpi_prefix(tools, shape.ranks, oversubscribe);
  argv.push_back(tools.sph);
  argv.push_back("run");
  if (resume) argv.push_back("--restart");
  argv.push_back((dir / (resume ? "checkpoint.h5" : "scene.toml")).string());
  argv.push_back("--out");
  argv.push_back(dir.string());
  if (!resume) argv.push_back("--overwrite");  // the case starts afresh: the folder's old run goes
  if (shape.threads > 0) {
    argv.push_back("--threads");
    argv.push_back(std::to_string(shape.threads));
  }
  return argv;
}

// What a case folder holds of an engine, from its lock and engine.done.
FolderEngine folder_engine(const std::filesystem::path& dir) {
  if (const auto h = lock_holder(dir)) return {FolderEngine::alive, h->run_id};
  if (const auto d = engine_done(dir)) return {FolderEngine::exited, d->run_id};
  return {};
}

// The run an engine finished, from its folder: done or failed as sph left it, or interrupted
// when it was stopped (a signal to its group, or its study's death).
RunOutcome outcome_of(const std::filesystem::path& dir, const EngineDone& e) {
  RunOutcome out = read_outcome(dir, e.exit_code, e.wall_s, false);
  if (e.how != "exited") {
    out.status = "interrupted";
    out.end_reason = "interrupted";
  }
  return out;
}

// --kill-stale: SIGTERM to every engine of these cases whose study died (it writes its
// checkpoint and exits), SIGKILL after 30 s; returns once their folders are free.
void stop_stale_engines(const std::string& study, const std::vector<PlannedCase>& cases, const Book& book) {
  std::vector<std::pair<std::filesystem::path, LockHolder>> stale;
  const std::string host = host_name();
  for (const auto& c : cases)
    if (const auto h = lock_holder(book.dir(c)); h && h->host == host && h->pid > 0 && !pid_alive(h->study_pid)) {
      kill(-static_cast<pid_t>(h->pid), SIGTERM);
      stale.emplace_back(book.dir(c), *h);
    }
  if (stale.empty()) return;
  std::cerr << fmt::format("study {}: stopping {} engines whose study died (--kill-stale)\n", study, stale.size());
  const auto start = std::chrono::steady_clock::now();
  bool killed = false;
  while (std::any_of(stale.begin(), stale.end(), [](const auto& s) { return lock_holder(s.first).has_value(); })) {
    if (!killed && std::chrono::steady_clock::now() - start > std::chrono::seconds(30)) {
      for (const auto& [dir, h] : stale) kill(-static_cast<pid_t>(h.pid), SIGKILL);
      killed = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

// The pending cases, `jobs` at a time on this machine; each finished run is recorded at once.
// A case whose engine outlived its study is not started again: the slot waits for that engine
// and records its run, or records the run it left behind.
int run_local(const Design& d, const RunOptions& o, const Tools& tools, const Shape& shape,
              const std::vector<PlannedCase>& cases, Book& book) {
  Store& store = book.store();
  install_stop_handler();
  if (o.kill_stale) stop_stale_engines(d.name, cases, book);
  std::vector<std::int64_t> run_ids(cases.size(), 0);
  std::vector<bool> waiting(cases.size(), false);  // the task waits for an adopted engine
  std::vector<std::size_t> pending(cases.size()), requeued;
  for (std::size_t i = 0; i < cases.size(); ++i) pending[i] = i;
  std::size_t n_failed = 0, n_busy = 0;
  const bool tty = isatty(STDERR_FILENO);
  const std::string cr = tty ? "\r\033[K" : "";
  const auto note = [&](const std::string& line) { std::cerr << fmt::format("{}study {}: {}\n", cr, d.name, line); };
  const auto record = [&](std::size_t i, const RunOutcome& out, int exit_code) {
    store.finish(run_ids[i], out);
    if (out.status == "failed") {
      ++n_failed;
      note(fmt::format("case {} failed ({}, exit {}): {}", cases[i].id, out.end_reason, exit_code,
                       tail_lines(out.stderr_tail, 1, 200)));
    }
  };
  PoolHooks hooks;
  hooks.start = [&](std::size_t task, Launch& l) {
    const std::size_t i = pending[task];
    const PlannedCase& c = cases[i];
    const auto dir = book.dir(c);
    waiting[i] = false;
    while (true) {
      const FolderEngine folder = folder_engine(dir);
      const bool resume = book.resumes(c);  // before the claim adds this run
      const Store::Claim claim = store.claim(book.start_of(c, "local"), o.force, o.retry_failed, run_ids[i], folder);
      if (claim == Store::Claim::adopted && folder.state == FolderEngine::alive) {
        const auto h = lock_holder(dir);
        note(fmt::format("case {}: its engine (pid {}, started {}) outlived its study; waiting for it "
                         "(--kill-stale stops it instead)", c.id, h ? h->pid : 0, h ? h->started : "?"));
        waiting[i] = true;
        l.wait_for = dir;
        return true;
      }
      if (claim == Store::Claim::adopted) {  // the engine finished after its study died
        const EngineDone e = *engine_done(dir);
        const RunOutcome out = outcome_of(dir, e);
        note(fmt::format("case {}: recorded the run its engine ended after its study died ({})", c.id, out.status));
        record(i, out, e.exit_code);
        continue;  // claim again: done, failed, or to be run (from its checkpoint)
      }
      if (claim == Store::Claim::busy) ++n_busy;
      if (claim != Store::Claim::claimed) return false;
      book.prepare(c, resume);
      l.argv = sph_argv(tools, shape, o.oversubscribe, dir, resume);
      l.stdout_path = dir / "stdout.txt";
      l.stderr_path = dir / "stderr.txt";
      l.timeout_s = d.timeout_s;
      l.folder = dir;
      l.run_id = static_cast<long>(run_ids[i]);
      l.die_with_parent = o.engines_die_with_study;
      return true;
    }
  };
  hooks.finish = [&](std::size_t task, const ProcResult& r) {
    const std::size_t i = pending[task];
    const auto dir = book.dir(cases[i]);
    if (waiting[i]) {
      if (r.interrupted) return;  // the run stays with its engine, for the next study to adopt
      const auto e = engine_done(dir);
      RunOutcome out;
      if (e && e->run_id == run_ids[i]) {
        out = outcome_of(dir, *e);
      } else {  // the engine and its supervisor were killed: nothing to record but the loss
        out = read_outcome(dir, 128 + SIGKILL, 0, false);
        out.status = "interrupted";
        out.end_reason = "interrupted";
      }
      note(fmt::format("case {}: recorded the run of the engine it waited for ({})", cases[i].id, out.status));
      record(i, out, e ? e->exit_code : 128 + SIGKILL);
      if (out.status == "interrupted") requeued.push_back(i);
      return;
    }
    RunOutcome out = read_outcome(dir, r.exit_code, r.wall_s, r.timed_out);
    if (r.interrupted) {
      out.status = "interrupted";
      out.end_reason = "interrupted";
    }
    record(i, out, r.exit_code);
  };
  hooks.progress = [&](const std::string& line) {
    if (tty) std::cerr << fmt::format("\r\033[Kstudy {}: {}", d.name, line) << std::flush;
    else std::cerr << fmt::format("study {}: {}\n", d.name, line);
  };
  bool completed = run_pool(pending.size(), shape.jobs, hooks);
  // An adopted engine that was stopped goes on from its checkpoint in a second pass.
  if (completed && !requeued.empty()) {
    pending = std::move(requeued);
    requeued.clear();
    completed = run_pool(pending.size(), shape.jobs, hooks);
  }
  if (tty) std::cerr << "\n";
  update_eq34(store, d.name, d.eq34_alpha, d.eq34_beta);
  store.refresh_view(d.name);
  if (!completed) {
    std::cerr << fmt::format("study {}: interrupted; finished cases are recorded in {}\n", d.name, o.db.string());
    return 130;
  }
  if (n_busy) std::cerr << fmt::format("study {}: {} cases were being run by another process\n", d.name, n_busy);
  return n_failed ? 1 : 0;
}

}  // namespace

int cmd_run(const Design& d, const RunOptions& o, const Tools& tools) {
  const Shape shape = shape_of(d, o);
  const std::vector<PlannedCase> cases = plan(d, resolve_with_engine);
  if (o.dry_run) return print_dry_run(d, cases, shape, tools);
  Store store(o.db.string());
  record(store, d, cases);
  Book book(store, d, o, shape, engine_version(tools));
  return o.launcher == "slurm" ? run_slurm(d, o, tools, shape, cases, book) : run_local(d, o, tools, shape, cases, book);
}

int cmd_collect(const std::filesystem::path& db, const std::string& study) {
  Store store(db.string());
  const Table t = store.query(
      "SELECT id, out_dir, study FROM runs WHERE status = 'submitted' AND (?1 = '' OR study = ?1) ORDER BY id", {study});
  std::size_t collected = 0, waiting = 0;
  std::set<std::string> studies;
  for (const auto& row : t.rows) {
    const std::filesystem::path dir = row[1].s;
    std::istringstream done(read_file(dir / "slurm.done"));
    int code = 0;
    double wall = 0;
    if (!(done >> code >> wall)) {
      ++waiting;
      continue;
    }
    store.finish(row[0].i, read_outcome(dir, code, wall, false));
    studies.insert(row[2].s);
    ++collected;
  }
  for (const auto& s : studies) {
    const Table st = store.query("SELECT design_text, design_path FROM studies WHERE name = ?1", {s});
    if (!st.rows.empty()) {
      const Design d = parse_design(st.rows[0][0].s, st.rows[0][1].s, std::filesystem::path(st.rows[0][1].s).parent_path());
      update_eq34(store, s, d.eq34_alpha, d.eq34_beta);
    }
    store.refresh_view(s);
  }
  std::cout << fmt::format("collected {} runs, {} still queued or running\n", collected, waiting);
  return 0;
}

int cmd_status(const std::filesystem::path& db, const std::string& study) {
  if (!std::filesystem::exists(db)) {
    std::cout << fmt::format("no database at {}\n", db.string());
    return 0;
  }
  Store store(db.string());
  const Table t = store.query(
      "SELECT sc.study AS study, COUNT(*) AS cases, "
      "SUM(r.status = 'done') AS done, SUM(r.status = 'failed') AS failed, "
      "SUM(r.status = 'running') AS running, SUM(r.status = 'submitted') AS submitted, "
      "SUM(r.status IS NULL OR r.status = 'interrupted') AS pending, ROUND(SUM(r.wall_time_s), 1) AS wall_s "
      "FROM study_cases sc LEFT JOIN runs r ON r.id = (SELECT MAX(id) FROM runs WHERE case_id = sc.case_id) "
      "WHERE ?1 = '' OR sc.study = ?1 GROUP BY sc.study ORDER BY sc.study",
      {study});
  std::cout << format_table(t);
  if (!study.empty()) {
    const Table f = store.query(
        "SELECT sc.case_id AS \"case\", r.status, r.exit_code, r.end_reason, ROUND(r.wall_time_s, 2) AS wall_s, "
        "r.host, r.started_at FROM study_cases sc LEFT JOIN runs r ON r.id = (SELECT MAX(id) FROM runs WHERE "
        "case_id = sc.case_id) WHERE sc.study = ?1 ORDER BY sc.ord",
        {study});
    std::cout << "\n" << format_table(f);
  }
  return 0;
}

int cmd_version(const Tools& tools, const std::filesystem::path& db) {
  std::cout << fmt::format("study {} (engine {}: {})\n", study_version(tools), tools.sph, engine_version(tools));
  if (!std::filesystem::is_regular_file(db)) {
    std::cout << fmt::format("{}: no database\n", db.string());
    return 0;
  }
  Store store(db.string());
  const Table t = store.query(
      "SELECT COALESCE(engine_version, '?'), COUNT(*), MAX(started_at) FROM runs GROUP BY 1 ORDER BY MAX(id) DESC");
  if (t.rows.empty()) std::cout << fmt::format("{}: no runs yet\n", db.string());
  for (const auto& r : t.rows)
    std::cout << fmt::format("{}: engine {} ({} runs, the last started {})\n", db.string(), r[0].str(), r[1].str(), r[2].str());
  return 0;
}

int cmd_query(const std::filesystem::path& db, const std::string& sql, const std::string& format) {
  if (!std::filesystem::is_regular_file(db)) fail("study query", "--db", db.string(), "an existing database (run a study first)");
  Store store(db.string());
  const Table t = store.query(sql);
  if (format == "csv") std::cout << format_csv(t);
  else if (format == "json") std::cout << format_json(t);
  else std::cout << format_table(t);
  return 0;
}

}  // namespace study
