// compare_runs A B POS_TOL REL_TOL: checks that run folder B agrees with run folder A
// (tests/mpi: the same scene on another number of ranks, or a restarted run).
//   - particles.h5: the same snapshots, each with the same number of particles, positions
//     (matched by particle id) within POS_TOL m;
//   - series.h5: particle_count and total_mass identical at every output, and every dataset of
//     A in B with the same shape, within REL_TOL of the dataset's largest magnitude;
//   - summary.toml: every numeric key but the run's own (wall time, ranks, threads) within
//     REL_TOL relative, every string key equal.
// Prints each disagreement and exits 1 if there is any.
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include <toml++/toml.h>

namespace {

int failures = 0;
void fail(const std::string& what) {
  std::printf("MISMATCH %s\n", what.c_str());
  ++failures;
}

std::vector<double> read(hid_t file, const std::string& path, std::vector<hsize_t>* dims = nullptr) {
  std::vector<double> out;
  if (H5Lexists(file, path.c_str(), H5P_DEFAULT) <= 0) return out;
  const hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  const hid_t s = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(s);
  std::vector<hsize_t> dd(rank);
  H5Sget_simple_extent_dims(s, dd.data(), nullptr);
  hsize_t n = 1;
  for (auto x : dd) n *= x;
  out.resize(n);
  if (n) H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  H5Sclose(s);
  H5Dclose(d);
  if (dims) *dims = dd;
  return out;
}

std::vector<std::int64_t> read_int64(hid_t file, const std::string& path) {
  std::vector<std::int64_t> out;
  if (H5Lexists(file, path.c_str(), H5P_DEFAULT) <= 0) return out;
  const hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  const hid_t s = H5Dget_space(d);
  out.resize(H5Sget_simple_extent_npoints(s));
  if (!out.empty()) H5Dread(d, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  H5Sclose(s);
  H5Dclose(d);
  return out;
}

std::vector<std::string> snapshot_groups(hid_t file) {
  std::vector<std::string> names;
  H5Literate(file, H5_INDEX_NAME, H5_ITER_INC, nullptr,
              [](hid_t, const char* name, const H5L_info_t*, void* op) -> herr_t {
                if (std::string(name).rfind("step_", 0) == 0) static_cast<std::vector<std::string>*>(op)->push_back(name);
                return 0;
              },
              &names);
  return names;
}

// Rows of a snapshot field in id order: collective (multi-rank) files list their rows in rank
// order with an `id` dataset; one-rank files are in id order already.
std::vector<double> by_id(hid_t file, const std::string& group, const std::string& field, std::size_t cols) {
  const auto v = read(file, group + "/" + field);
  const auto ids = read_int64(file, group + "/id");
  if (ids.empty()) return v;
  if (ids.size() * cols != v.size()) { fail(group + ": id and " + field + " sizes differ"); return v; }
  std::vector<std::size_t> order(ids.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return ids[a] < ids[b]; });
  std::vector<double> out;
  out.reserve(v.size());
  for (std::size_t k : order) out.insert(out.end(), v.begin() + k * cols, v.begin() + (k + 1) * cols);
  for (std::size_t k = 1; k < order.size(); ++k)
    if (ids[order[k]] == ids[order[k - 1]]) fail(group + ": particle id " + std::to_string(ids[order[k]]) + " twice");
  return out;
}

void flatten(const toml::table& t, const std::string& prefix, std::map<std::string, toml::node_view<const toml::node>>& out) {
  for (const auto& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const auto* sub = v.as_table()) flatten(*sub, key, out);
    else out.emplace(key, toml::node_view<const toml::node>(v));
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: compare_runs A B POS_TOL REL_TOL\n");
    return 2;
  }
  const std::string a = argv[1], b = argv[2];
  const double pos_tol = std::stod(argv[3]), rel_tol = std::stod(argv[4]);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);

  // Snapshots.
  const hid_t fa = H5Fopen((a + "/particles.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t fb = H5Fopen((b + "/particles.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (fa < 0 || fb < 0) { fail("particles.h5 missing"); return 1; }
  const auto ga = snapshot_groups(fa), gb = snapshot_groups(fb);
  if (ga != gb) fail("snapshot groups differ: " + std::to_string(ga.size()) + " vs " + std::to_string(gb.size()));
  if (ga.empty()) fail("no snapshots");
  double worst = 0.0;
  for (const auto& g : ga) {
    const auto xa = by_id(fa, g, "position", 3), xb = by_id(fb, g, "position", 3);
    if (xa.size() != xb.size()) { fail(g + ": " + std::to_string(xa.size() / 3) + " vs " + std::to_string(xb.size() / 3) + " particles"); continue; }
    for (std::size_t k = 0; k < xa.size(); ++k) worst = std::max(worst, std::abs(xa[k] - xb[k]));
  }
  std::printf("snapshots: %zu, largest position difference %.3e m (tolerance %.1e)\n", ga.size(), worst, pos_tol);
  if (!(worst <= pos_tol)) fail("positions differ by " + std::to_string(worst) + " m");
  H5Fclose(fa);
  H5Fclose(fb);
  // particles.xdmf points at every snapshot of particles.h5.
  for (const std::string& dir : {a, b}) {
    std::ifstream in(dir + "/particles.xdmf");
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::size_t grids = 0;
    for (std::size_t p = text.find("GridType=\"Uniform\""); p != std::string::npos; p = text.find("GridType=\"Uniform\"", p + 1)) ++grids;
    if (grids != ga.size()) fail(dir + "/particles.xdmf has " + std::to_string(grids) + " grids for " + std::to_string(ga.size()) + " snapshots");
  }

  // Series: particle count and mass at every output.
  const hid_t sa = H5Fopen((a + "/series.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t sb = H5Fopen((b + "/series.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (sa < 0 || sb < 0) { fail("series.h5 missing"); return 1; }
  for (const char* name : {"particle_count", "total_mass"}) {
    const auto va = read(sa, name), vb = read(sb, name);
    if (va.empty()) fail(std::string(name) + " missing");
    if (va != vb) fail(std::string(name) + " differs at some output");
    else std::printf("%s: identical at all %zu outputs\n", name, va.size());
  }
  std::vector<std::string> datasets;
  H5Ovisit(sa, H5_INDEX_NAME, H5_ITER_INC,
           [](hid_t, const char* name, const H5O_info_t* info, void* op) -> herr_t {
             if (info->type == H5O_TYPE_DATASET) static_cast<std::vector<std::string>*>(op)->push_back(name);
             return 0;
           },
           &datasets);
  double worst_series = 0.0;
  for (const auto& name : datasets) {
    std::vector<hsize_t> da, db;
    const auto va = read(sa, name, &da), vb = read(sb, name, &db);
    if (da != db) { fail("series " + name + ": shapes differ"); continue; }
    double scale = 0.0, diff = 0.0;
    for (std::size_t k = 0; k < va.size(); ++k) {
      scale = std::max({scale, std::abs(va[k]), std::abs(vb[k])});
      diff = std::max(diff, std::abs(va[k] - vb[k]));
    }
    const double rel = scale > 0 ? diff / scale : 0.0;
    worst_series = std::max(worst_series, rel);
    if (!(rel <= rel_tol)) fail("series " + name + " differs by " + std::to_string(rel) + " relative");
  }
  std::printf("series: %zu datasets, largest relative difference %.3e\n", datasets.size(), worst_series);
  H5Fclose(sa);
  H5Fclose(sb);

  // Summary.
  std::map<std::string, toml::node_view<const toml::node>> ka, kb;
  const toml::table ta = toml::parse_file(a + "/summary.toml"), tb = toml::parse_file(b + "/summary.toml");
  flatten(ta, "", ka);
  flatten(tb, "", kb);
  int compared = 0;
  double worst_rel = 0.0;
  for (const auto& [k, va] : ka) {
    if (k == "wall_time_s" || k == "ranks" || k == "threads" || k == "restarts") continue;
    auto it = kb.find(k);
    if (it == kb.end()) { fail("summary key " + k + " missing in B"); continue; }
    const auto vb = it->second;
    if (va.is_string()) {
      if (va.value<std::string>() != vb.value<std::string>()) fail("summary " + k + " differs");
      continue;
    }
    const auto da = va.value<double>(), db = vb.value<double>();
    if (!da || !db) continue;
    const double scale = std::max(std::abs(*da), std::abs(*db));
    const double rel = scale > 0 ? std::abs(*da - *db) / scale : 0.0;
    worst_rel = std::max(worst_rel, rel);
    ++compared;
    if (!(rel <= rel_tol)) fail("summary " + k + ": " + std::to_string(*da) + " vs " + std::to_string(*db));
  }
  for (const auto& [k, v] : kb)
    if (!ka.count(k)) fail("summary key " + k + " missing in A");
  std::printf("summary: %d numeric keys, largest relative difference %.3e (tolerance %.1e)\n", compared, worst_rel, rel_tol);
  std::printf("%s\n", failures ? "FAIL" : "OK");
  return failures ? 1 : 0;
}
