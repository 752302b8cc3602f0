#pragma once
// Checkpoint and restart: what a run needs to continue exactly, by name.
//   /particles: the material's rows of every field Particles::for_each_field marks as saved,
//       plus x_build, the positions of the last neighbour-list build (a restart rebuilds the
//       same lists from them);
//   /state: named scalars (and a few named arrays): the solver's state ("solver.*"), the
//       driver's ("run.*") and every probe's, each under names of its own;
//   /series: series.h5 so far.
// Writing is collective: every rank writes its rows, then rank 0 adds the state and the series
// and moves the file into place atomically (a kill while writing leaves the previous one).
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include <fmt/format.h>

#include "core/particles.hpp"
#include "core/solver.hpp"
#include "io/output.hpp"
#include "parallel/collectives.hpp"
#include "parallel/communicator.hpp"
#include "scene/scene.hpp"

namespace sph {

// The state entries a checkpoint is being given (the writing side of CheckpointState).
class StateWriter {
 public:
  explicit StateWriter(std::map<std::string, std::vector<double>>& state) : state_(state) {}
  void put(const std::string& name, double v) { state_[name] = {v}; }
  // An optional value: absent is an empty entry.
  void put(const std::string& name, const std::optional<double>& v) {
    state_[name] = v ? std::vector<double>{*v} : std::vector<double>{};
  }
  void put_array(const std::string& name, const std::vector<double>& v) { state_[name] = v; }

 private:
  std::map<std::string, std::vector<double>>& state_;
};

// The state entries and the series of a checkpoint being restored. Every getter throws
// std::runtime_error naming the entry when it is missing or has the wrong length.
class StateReader {
 public:
  explicit StateReader(const io::Checkpoint& c) : c_(c) {}
  double number(const std::string& name) const { return array(name, 1)[0]; }
  std::optional<double> optional(const std::string& name) const {
    const std::vector<double>& v = c_.get(name);
    if (v.size() > 1)
      throw std::runtime_error(fmt::format("checkpoint: state '{}' has {} values, expected 0 or 1", name, v.size()));
    return v.empty() ? std::nullopt : std::optional<double>(v[0]);
  }
  const std::vector<double>& array(const std::string& name, std::size_t n) const {
    const std::vector<double>& v = c_.get(name);
    if (v.size() != n)
      throw std::runtime_error(fmt::format("checkpoint: state '{}' has {} values, expected {}", name, v.size(), n));
    return v;
  }
  // A 1-D series dataset so far.
  const std::vector<double>& series(const std::string& path) const {
    const auto it = c_.series.datasets.find(path);
    if (it == c_.series.datasets.end()) throw std::runtime_error(fmt::format("checkpoint: no series '{}'", path));
    return it->second.values;
  }
  // Every 1-D series dataset under `prefix` ("structures/"), by path.
  std::map<std::string, std::vector<double>> series_under(const std::string& prefix) const {
    std::map<std::string, std::vector<double>> out;
    for (const auto& [path, d] : c_.series.datasets)
      if (d.cols == 0 && path.starts_with(prefix)) out[path] = d.values;
    return out;
  }
  const io::Checkpoint& checkpoint() const { return c_; }

 private:
  const io::Checkpoint& c_;
};

// The doubles of one element of a field, and back.
template <class T>
constexpr std::size_t field_columns() {
  if constexpr (std::is_arithmetic_v<T>) return 1;
  else return static_cast<std::size_t>(T::SizeAtCompileTime);
}
template <class T>
void append_values(std::vector<double>& out, const T& v) {
  if constexpr (std::is_arithmetic_v<T>) out.push_back(static_cast<double>(v));
  else out.insert(out.end(), v.data(), v.data() + T::SizeAtCompileTime);
}
template <class T>
T element_at(const std::vector<double>& values, std::size_t row) {
  constexpr std::size_t c = field_columns<T>();
  if constexpr (std::is_arithmetic_v<T>) return static_cast<T>(values[row]);
  else {
    T v;
    for (std::size_t a = 0; a < c; ++a) v.data()[a] = values[c * row + a];
    return v;
  }
}

// The material's rows of every saved field, by name, and x_build (`build_position(i)`, where
// particle i stood at the last list build: P.x is the mid-increment position by then).
template <class Set, class BuildPosition>
io::Checkpoint checkpoint_rows(const Set& P, BuildPosition&& build_position) {
  const std::size_t n = P.n_material;
  io::Checkpoint c;
  c.id.assign(P.id.begin(), P.id.begin() + n);
  Set::for_each_field(P, [&](const FieldInfo& f, const auto& a) {
    if (!f.saved) return;
    using T = typename std::decay_t<decltype(a)>::value_type;
    io::CheckpointField out{f.name, field_columns<T>(), {}};
    out.values.reserve(out.cols * n);
    for (std::size_t i = 0; i < n; ++i) append_values(out.values, a[i]);
    c.fields.push_back(std::move(out));
  });
  io::CheckpointField xb{"x_build", field_columns<std::decay_t<decltype(build_position(0))>>(), {}};
  for (std::size_t i = 0; i < n; ++i) append_values(xb.values, build_position(i));
  c.fields.push_back(std::move(xb));
  return c;
}

// The scene's particles with the material replaced by the checkpoint's (all rows): the walls
// and their keys as built from the scene, the material's keys from its ids, every saved field
// from the checkpoint and every other one zero, but x at the build positions and v and rho at
// the step-start values (the next step overwrites all but the saved fields).
template <class Set>
void load_material(Set& P, const io::Checkpoint& c) {
  if (P.key.size() != P.n_owned()) P.assign_keys();  // wall keys follow the scene's material
  const std::size_t n = c.id.size(), nm = P.n_material, nw = P.n_wall;
  auto rows = [&]<class T>(const std::string& name, std::vector<T>& out) {
    const io::CheckpointField& f = c.field(name);
    if (f.cols != field_columns<T>())
      throw std::runtime_error(fmt::format("checkpoint: particle field '{}' has {} columns, expected {}", name,
                                           f.cols, field_columns<T>()));
    for (std::size_t i = 0; i < n; ++i) out.push_back(element_at<T>(f.values, i));
  };
  Set::for_each_field(P, [&](const FieldInfo& f, auto& a) {
    using T = typename std::decay_t<decltype(a)>::value_type;
    if (f.kind == FieldKind::scratch || f.kind == FieldKind::identity) return;
    std::vector<T> out;
    out.reserve(n + nw);
    if (f.saved) rows(f.name, out);
    else out.assign(n, zero_value<T>());
    if (f.kind == FieldKind::evaluation) out.insert(out.end(), a.begin() + nm, a.begin() + nm + nw);
    a.swap(out);
  });
  std::vector<typename std::decay_t<decltype(P.x)>::value_type> x_build;
  rows("x_build", x_build);
  std::copy(x_build.begin(), x_build.end(), P.x.begin());
  std::copy(P.v_n.begin(), P.v_n.end(), P.v.begin());
  std::copy(P.rho_n.begin(), P.rho_n.end(), P.rho.begin());
  for (std::size_t i = 0; i < n; ++i) P.key[i] = static_cast<std::uint64_t>(c.id[i]) << 16;
  P.id = c.id;
  P.n_material = n;
}

// The solver's state under "solver.*", with the tallies of removed particles summed over the
// ranks (collective), so that a restart on any number of ranks goes on from them.
inline void save_solver_state(StateWriter& w, SolverState st, parallel::Communicator& comm) {
  double tally[3] = {static_cast<double>(st.removed), st.removed_mass, st.removed_energy};
  comm.sum(tally);
  w.put("solver.step", static_cast<double>(st.step));
  w.put("solver.v_max", st.v_max);
  w.put("solver.removed", tally[0]);
  w.put("solver.removed_mass", tally[1]);
  w.put("solver.removed_energy", tally[2]);
  w.put("solver.max_penetration", comm.max(st.max_penetration));
  w.put("solver.last_sort", static_cast<double>(st.last_sort));
  w.put("solver.rebuild", st.rebuild ? 1.0 : 0.0);
  w.put("solver.peak_speed", st.peak_speed);
}

// The solver's state of a checkpoint; the removal tallies of all ranks go to the rank `owner`.
inline SolverState restored_solver_state(const StateReader& r, bool owner) {
  const double own = owner ? 1.0 : 0.0;
  return {static_cast<std::int64_t>(r.number("solver.step")),
          r.number("solver.v_max"),
          static_cast<std::int64_t>(own * r.number("solver.removed")),
          own * r.number("solver.removed_mass"),
          own * r.number("solver.removed_energy"),
          r.number("solver.max_penetration"),
          static_cast<std::int64_t>(r.number("solver.last_sort")),
          r.number("solver.rebuild") != 0.0,
          r.number("solver.peak_speed")};
}

// Writes checkpoint.h5 into a run folder (collective). `state` adds the driver's and the
// probes' entries (on rank 0 only); `series` is series.h5 so far.
class CheckpointWriter {
 public:
  CheckpointWriter(std::string out_dir, const Scene& scene, std::int64_t last_step)
      : path_(out_dir + "/checkpoint.h5"), scene_(scene), last_(last_step) {}
  const std::string& path() const { return path_; }

  // False when this step's checkpoint exists already.
  template <class Solver>
  bool write(const Solver& solver, parallel::Communicator& comm, const std::function<void(StateWriter&)>& state,
             const io::SeriesData* series) {
    if (last_ == solver.steps()) return false;
    io::Checkpoint c = checkpoint_rows(solver.P, [&](std::size_t i) { return solver.build_position(i); });
    StateWriter w(c.state);
    save_solver_state(w, solver.state(), comm);
    const auto [offset, total] = parallel::rows_of_rank(comm, c.id.size());
    const std::string tmp = path_ + ".tmp";
    io::write_checkpoint_rows(tmp, c, offset, total, comm.size() > 1 ? comm.native_handle() : nullptr);
    comm.any(false);  // a barrier: every rank's rows are in the file
    if (comm.rank() == 0) {
      c.scene = to_toml(scene_);
      c.scene_name = scene_.name;
      state(w);
      c.series = *series;
      io::write_checkpoint_state(tmp, c);
      io::replace_file(tmp, path_);
    }
    last_ = solver.steps();
    return true;
  }

 private:
  std::string path_;
  const Scene& scene_;
  std::int64_t last_;
};

}  // namespace sph
