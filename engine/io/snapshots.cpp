// particles.h5 and its Xdmf index: one group per snapshot, serial or written collectively by
// every rank.
#include "io/output.hpp"
#include "io/hdf5.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace sph::io {

using namespace detail;

// Besides one group per snapshot, particles.h5 holds /connectivity = 0, 1, ..., N-1 (int64,
// N the most particles of any snapshot so far). Each grid's Polyvertex topology takes its first
// n entries: without explicit connectivity ParaView's Xdmf3 readers build points but no cells,
// so nothing is drawn.
struct SnapshotWriter::Impl {
  struct Snapshot {
    double time;
    std::string group;
    std::size_t n;
  };
  std::string h5_path;
  std::string xdmf_path;
  Handle file;
  Handle connectivity;
  hsize_t connectivity_size = 0;
  hid_t dxpl = H5P_DEFAULT;  // data transfer properties
  Handle collective_dxpl;    // collective MPI-IO transfers (parallel files)
  bool parallel = false;
  int rank = 0;
  std::vector<Snapshot> snapshots;
  std::set<std::int64_t> steps;

  void grow_connectivity(hsize_t n);
  void write(double time, std::int64_t step, const ParticleFields& fields, std::uint64_t offset,
             std::uint64_t total);
  std::string xdmf() const;
  void reopen(hid_t fapl, std::int64_t after);
};

// Creates /connectivity on the first call; extends it to at least n entries.
void SnapshotWriter::Impl::grow_connectivity(hsize_t n) {
  const std::string object = "/connectivity";
  const Where where{h5_path, object};
  if (connectivity.get() < 0) {
    const hsize_t dims[1] = {0};
    const hsize_t maxdims[1] = {H5S_UNLIMITED};
    const hsize_t chunk[1] = {65536};
    Handle space =
        checked(H5Screate_simple(1, dims, maxdims), H5Sclose, where, "H5Screate_simple");
    Handle dcpl = checked(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, where, "H5Pcreate");
    check(H5Pset_chunk(dcpl.get(), 1, chunk), where, "H5Pset_chunk");
    connectivity = checked(H5Dcreate2(file.get(), object.c_str(), H5T_STD_I64LE, space.get(),
                                      H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                           H5Dclose, where, "H5Dcreate2");
  }
  if (n <= connectivity_size) return;
  const hsize_t new_dims[1] = {n};
  check(H5Dset_extent(connectivity.get(), new_dims), where, "H5Dset_extent");
  std::vector<std::int64_t> ids(n - connectivity_size);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    ids[i] = static_cast<std::int64_t>(connectivity_size + i);
  }
  Handle file_space = checked(H5Dget_space(connectivity.get()), H5Sclose, where, "H5Dget_space");
  const hsize_t start[1] = {connectivity_size};
  const hsize_t count[1] = {ids.size()};
  check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr),
        where, "H5Sselect_hyperslab");
  Handle mem_space = checked(H5Screate_simple(1, count, nullptr), H5Sclose, where,
                             "H5Screate_simple");
  connectivity_size = n;
  if (parallel && rank != 0) return;  // the extent is collective; rank 0 writes the values
  check(H5Dwrite(connectivity.get(), H5T_NATIVE_INT64, mem_space.get(), file_space.get(), dxpl,
                 ids.data()),
        where, "H5Dwrite");
}

std::string SnapshotWriter::Impl::xdmf() const {
  static constexpr std::string_view h5_name = "particles.h5";  // relative: the run folder moves
  std::string out;
  out += "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  const auto data_item = [&](const std::string& group, std::string_view field, std::size_t n,
                             int components, std::string_view type = "Float") {
    const std::string dims =
        components == 1 ? fmt::format("{}", n) : fmt::format("{} {}", n, components);
    return fmt::format(
        "          <DataItem Dimensions=\"{}\" NumberType=\"{}\" Precision=\"8\" "
        "Format=\"HDF\">{}:/{}/{}</DataItem>\n",
        dims, type, h5_name, group, field);
  };
  for (const Snapshot& s : snapshots) {
    out += fmt::format("      <Grid Name=\"{}\" GridType=\"Uniform\">\n", s.group);
    out += fmt::format("        <Time Value=\"{}\"/>\n", s.time);
    const std::string topology = fmt::format(
        "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" "
        "NodesPerElement=\"1\"",
        s.n);
    if (s.n == 0) {
      out += topology + "/>\n";
    } else {
      out += topology + ">\n";
      out += fmt::format(
          "          <DataItem ItemType=\"HyperSlab\" Dimensions=\"{0}\" Type=\"HyperSlab\">\n"
          "            <DataItem Dimensions=\"3 1\" Format=\"XML\">0 1 {0}</DataItem>\n"
          "            <DataItem Dimensions=\"{1}\" NumberType=\"Int\" Precision=\"8\" "
          "Format=\"HDF\">{2}:/connectivity</DataItem>\n"
          "          </DataItem>\n",
          s.n, connectivity_size, h5_name);
      out += "        </Topology>\n";
    }
    out += "        <Geometry GeometryType=\"XYZ\">\n";
    out += data_item(s.group, "position", s.n, 3);
    out += "        </Geometry>\n";
    const std::pair<std::string_view, int> fields[] = {
        {"velocity", 3}, {"density", 1}, {"pressure", 1}, {"strain_rate", 1}, {"speed", 1}, {"id", 1}};
    for (const auto& [field, components] : fields) {
      out += fmt::format(
          "        <Attribute Name=\"{}\" AttributeType=\"{}\" Center=\"Node\">\n", field,
          components == 3 ? "Vector" : "Scalar");
      out += data_item(s.group, field, s.n, components, field == "id" ? "Int" : "Float");
      out += "        </Attribute>\n";
    }
    out += "      </Grid>\n";
  }
  out += "    </Grid>\n";
  return xdmf_document(out);
}

// Opens an existing particles.h5 and keeps its snapshots up to step `after` (all ranks make the
// same metadata calls: the deletions are collective in a parallel file).
void SnapshotWriter::Impl::reopen(hid_t fapl, std::int64_t after) {
  const Where where{h5_path, "/"};
  file = checked(H5Fopen(h5_path.c_str(), H5F_ACC_RDWR, fapl), H5Fclose, where,
                 "H5Fopen (to continue it on a restart; move it away to start a new one)");
  for (const std::string& name : link_names(file.get(), where)) {
    if (name.rfind("step_", 0) != 0) continue;
    const Where at{h5_path, "/" + name};
    Handle g = checked(H5Gopen2(file.get(), name.c_str(), H5P_DEFAULT), H5Gclose, at, "H5Gopen2");
    const auto step = read_attribute<std::int64_t>(g.get(), "step", at);
    const auto time = read_attribute<double>(g.get(), "time", at);
    Handle pos = open_dataset(g.get(), "position", at);
    const std::vector<hsize_t> dims = dataset_dims(pos.get(), at);
    pos.reset();
    g.reset();
    if (step.size() != 1 || time.size() != 1 || dims.empty())
      throw std::runtime_error(fmt::format("'{}', group '{}': not a snapshot", h5_path, name));
    if (step[0] > after) {
      check(H5Ldelete(file.get(), name.c_str(), H5P_DEFAULT), at, "H5Ldelete");
      continue;
    }
    snapshots.push_back({time[0], name, static_cast<std::size_t>(dims[0])});
    steps.insert(step[0]);
  }
  const Where cw{h5_path, "/connectivity"};
  connectivity = open_dataset(file.get(), "connectivity", cw);
  connectivity_size = dataset_dims(connectivity.get(), cw).at(0);
}

SnapshotWriter::SnapshotWriter(const std::string& dir, const void* mpi_comm, int rank,
                               std::int64_t continue_after)
    : impl_(std::make_unique<Impl>()) {
  impl_->parallel = mpi_comm != nullptr;
  impl_->rank = rank;
  silence_hdf5();
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    throw std::runtime_error(
        fmt::format("cannot create snapshot directory '{}': {}", dir, ec.message()));
  }
  impl_->h5_path = (std::filesystem::path(dir) / "particles.h5").string();
  impl_->xdmf_path = (std::filesystem::path(dir) / "particles.xdmf").string();
  const bool keep = continue_after >= 0 && std::filesystem::exists(impl_->h5_path, ec);
  // particles.xdmf appears with the first snapshot (ParaView 5.11's XDMF reader crashes on an
  // empty collection); one left by an earlier run would point into the truncated h5 file (or,
  // on a restart, at snapshots past the checkpoint: it is written again below).
  if (rank == 0 || !keep) std::filesystem::remove(impl_->xdmf_path, ec);
  if (ec) {
    throw std::runtime_error(
        fmt::format("cannot remove old '{}': {}", impl_->xdmf_path, ec.message()));
  }
  Handle fapl = file_access(Where{impl_->h5_path, "/"}, mpi_comm);
  if (keep) impl_->reopen(fapl.get(), continue_after);
  else impl_->file = create_file(impl_->h5_path, fapl.get());
#ifdef H5_HAVE_PARALLEL
  if (impl_->parallel) {
    const Where where{impl_->h5_path, "/"};
    impl_->collective_dxpl = checked(H5Pcreate(H5P_DATASET_XFER), H5Pclose, where, "H5Pcreate(xfer)");
    check(H5Pset_dxpl_mpio(impl_->collective_dxpl.get(), H5FD_MPIO_COLLECTIVE), where, "H5Pset_dxpl_mpio");
  }
#endif
  impl_->grow_connectivity(0);
  if (keep && rank == 0 && !impl_->snapshots.empty()) write_text_file(impl_->xdmf_path, impl_->xdmf());
}

SnapshotWriter::~SnapshotWriter() {
  impl_->connectivity.reset();
  impl_->collective_dxpl.reset();
  impl_->file.reset();
}

void SnapshotWriter::write(double time, std::int64_t step, const ParticleFields& fields) {
  if (impl_->parallel) throw std::logic_error("SnapshotWriter::write on a parallel file: use write_collective");
  const std::size_t n = fields.position.size() / 3;
  impl_->write(time, step, fields, 0, n);
}

void SnapshotWriter::write_collective(double time, std::int64_t step, const ParticleFields& fields,
                                      std::uint64_t offset, std::uint64_t total) {
  if (!impl_->parallel) throw std::logic_error("SnapshotWriter::write_collective on a serial file");
  impl_->write(time, step, fields, offset, total);
}

// This process's rows [offset, offset + n) of every dataset of the snapshot (all of them when
// serial). In a parallel file the metadata calls are collective: every rank makes them with the
// same arguments.
void SnapshotWriter::Impl::write(double time, std::int64_t step, const ParticleFields& fields, std::uint64_t offset,
                                 std::uint64_t total) {
  const std::string& path = h5_path;
  if (step < 0) throw std::invalid_argument(fmt::format("snapshot in '{}': negative step {}", path, step));
  const std::string group = fmt::format("step_{:09d}", step);
  if (!std::isfinite(time)) {
    throw std::invalid_argument(
        fmt::format("snapshot '{}' in '{}': time is not finite ({})", group, path, time));
  }
  if (steps.contains(step)) {
    throw std::invalid_argument(fmt::format("snapshot '{}' in '{}': step written twice", group, path));
  }
  if (fields.position.size() % 3 != 0) {
    throw std::invalid_argument(fmt::format("snapshot '{}' in '{}': position has {} values, not a multiple of 3",
                                            group, path, fields.position.size()));
  }
  const std::size_t n = fields.position.size() / 3;
  const std::pair<std::string_view, std::size_t> sizes[] = {
      {"velocity", fields.velocity.size()}, {"density", fields.density.size()},
      {"pressure", fields.pressure.size()}, {"strain_rate", fields.strain_rate.size()},
      {"id", fields.id.size()}};
  for (const auto& [field, size] : sizes) {
    const std::size_t expected = field == "velocity" ? 3 * n : n;
    if (size != expected) {
      throw std::invalid_argument(fmt::format("snapshot '{}' in '{}': {} has {} values, expected {} for {} particles",
                                              group, path, field, size, expected, n));
    }
  }
  if (offset + n > total) {
    throw std::invalid_argument(fmt::format("snapshot '{}' in '{}': rows [{}, {}) past the total {}", group, path,
                                            offset, offset + n, total));
  }
  std::vector<double> speed(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double* v = &fields.velocity[3 * i];
    speed[i] = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  }

  const std::string object = "/" + group;
  const Where where{path, object};
  Handle g = checked(H5Gcreate2(file.get(), group.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                     where, "H5Gcreate2");
  const hid_t xfer = parallel ? collective_dxpl.get() : dxpl;
  const auto field = [&](const char* name, hsize_t cols, std::span<const double> values) {
    write_rows(g.get(), name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, values.data(), total, cols, offset, n, xfer,
               Where{path, object + "/" + name});
  };
  field("position", 3, fields.position);
  field("velocity", 3, fields.velocity);
  field("density", 1, fields.density);
  field("pressure", 1, fields.pressure);
  field("strain_rate", 1, fields.strain_rate);
  field("speed", 1, speed);
  write_rows(g.get(), "id", H5T_STD_I64LE, H5T_NATIVE_INT64, fields.id.data(), total, 1, offset, n, xfer,
             Where{path, object + "/id"});
  grow_connectivity(total);
  write_attribute(g.get(), "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &time, 1, true, where);
  write_attribute(g.get(), "step", H5T_STD_I64LE, H5T_NATIVE_INT64, &step, 1, true, where);
  g.close(where, "H5Gclose");
  // The h5 file must hold the data before the XDMF file points to it.
  check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), where, "H5Fflush");
  snapshots.push_back({time, group, static_cast<std::size_t>(total)});
  steps.insert(step);
  if (rank == 0) write_text_file(xdmf_path, xdmf());
}

}  // namespace sph::io
