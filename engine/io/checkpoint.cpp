// checkpoint.h5: the particles' rows (written collectively), the solver and probe state, the
// scene and the series so far; and the durable replacement of one file by another.
#include "io/output.hpp"
#include "io/hdf5.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <span>

#include <fcntl.h>
#include <unistd.h>

namespace sph::io {

using namespace detail;

const CheckpointField& Checkpoint::field(const std::string& name) const {
  for (const CheckpointField& f : fields)
    if (f.name == name) return f;
  throw std::runtime_error(fmt::format("checkpoint: no particle field '{}'", name));
}

const std::vector<double>& Checkpoint::get(const std::string& name) const {
  const auto it = state.find(name);
  if (it == state.end()) throw std::runtime_error(fmt::format("checkpoint: no state entry '{}'", name));
  return it->second;
}

namespace {
// The layout of /particles and /state (sim/checkpoint.hpp): a checkpoint of another format is
// refused here, before a restart touches its run folder.
constexpr std::int64_t checkpoint_format = 5;

// A double dataset of the shape of `space`, written whole (serial file).
void write_doubles(hid_t parent, const std::string& name, const Handle& space, std::span<const double> v,
                   hid_t lcpl, const Where& where) {
  Handle dset = checked(H5Dcreate2(parent, name.c_str(), H5T_IEEE_F64LE, space.get(), lcpl,
                                   H5P_DEFAULT, H5P_DEFAULT),
                        H5Dclose, where, "H5Dcreate2");
  if (!v.empty())
    check(H5Dwrite(dset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), where,
          "H5Dwrite");
  dset.close(where, "H5Dclose");
}
}  // namespace

void write_checkpoint_rows(const std::string& path, const Checkpoint& local, std::uint64_t offset,
                           std::uint64_t total, const void* mpi_comm) {
  silence_hdf5();
  const Where where{path, "/particles"};
  const std::size_t n = local.id.size();
  for (const CheckpointField& f : local.fields)
    if (f.cols == 0 || f.values.size() != n * f.cols)
      throw std::invalid_argument(fmt::format("checkpoint '{}': field '{}' has {} values for {} rows of {}",
                                              path, f.name, f.values.size(), n, f.cols));
  Handle fapl = file_access(where, mpi_comm);
  Handle file = create_file(path, fapl.get());
  Handle dxpl;
  hid_t xfer = H5P_DEFAULT;
#ifdef H5_HAVE_PARALLEL
  if (mpi_comm) {
    dxpl = checked(H5Pcreate(H5P_DATASET_XFER), H5Pclose, where, "H5Pcreate(xfer)");
    check(H5Pset_dxpl_mpio(dxpl.get(), H5FD_MPIO_COLLECTIVE), where, "H5Pset_dxpl_mpio");
    xfer = dxpl.get();
  }
#endif
  Handle g = checked(H5Gcreate2(file.get(), "particles", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                     H5Gclose, where, "H5Gcreate2");
  write_rows(g.get(), "id", H5T_STD_I64LE, H5T_NATIVE_INT64, local.id.data(), total, 1, offset, n,
             xfer, Where{path, "/particles/id"});
  for (const CheckpointField& f : local.fields)
    write_rows(g.get(), f.name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, f.values.data(), total, f.cols,
               offset, n, xfer, Where{path, "/particles/" + f.name});
  g.close(where, "H5Gclose");
  dxpl.reset();
  file.close(where, "H5Fclose");
}

void write_checkpoint_state(const std::string& path, const Checkpoint& c) {
  silence_hdf5();
  const Where where{path, "/"};
  Handle fapl = file_access(where);
  Handle file = checked(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()), H5Fclose, where, "H5Fopen");
  Handle lcpl = intermediate_groups(where);
  write_attribute(file.get(), "format", H5T_STD_I64LE, H5T_NATIVE_INT64, &checkpoint_format, 1, true,
                  where);
  write_string_attribute(file.get(), "scene", c.scene, where);
  write_string_attribute(file.get(), "scene_name", c.scene_name, where);
  for (const auto& [name, v] : c.state) {
    const Where at{path, "/state/" + name};
    write_doubles(file.get(), "state/" + name, simple_space({v.size()}, at), v, lcpl.get(), at);
  }
  Handle series = checked(H5Gcreate2(file.get(), "series", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                          H5Gclose, where, "H5Gcreate2(series)");
  for (const auto& [name, d] : c.series.datasets) {
    const Where at{path, "/series/" + name};
    const hsize_t rows = d.cols == 0 ? d.values.size() : d.values.size() / d.cols;
    write_doubles(series.get(), name, d.cols == 0 ? simple_space({rows}, at) : simple_space({rows, d.cols}, at),
                  d.values, lcpl.get(), at);
  }
  for (const auto& [object, attributes] : c.series.attributes) {
    const std::string obj = object.empty() ? "." : object;
    const Where at{path, "/series/" + object};
    Handle h = checked(H5Oopen(series.get(), obj.c_str(), H5P_DEFAULT), H5Oclose, at, "H5Oopen");
    for (const auto& [name, values] : attributes)
      write_attribute(h.get(), name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, values.data(), values.size(), false,
                      at);
  }
  series.close(where, "H5Gclose");
  file.close(where, "H5Fclose");
}

Checkpoint read_checkpoint(const std::string& path) {
  silence_hdf5();
  const Where where{path, "/"};
  Handle fapl = file_access(where);
  Handle file = checked(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose, where, "H5Fopen");
  const auto format = read_attribute<std::int64_t>(file.get(), "format", where);
  if (format.size() != 1 || format[0] != checkpoint_format)
    throw std::runtime_error(fmt::format("checkpoint '{}': format {}, written by another version of sph "
                                         "(this build reads format {}; run the scene again from t = 0)",
                                         path, format.empty() ? -1 : format[0], checkpoint_format));
  Checkpoint c;
  c.scene = read_string_attribute(file.get(), "scene", where);
  c.scene_name = read_string_attribute(file.get(), "scene_name", where);
  {
    const Where at{path, "/particles"};
    Handle g = checked(H5Gopen2(file.get(), "particles", H5P_DEFAULT), H5Gclose, at, "H5Gopen2");
    c.id = read_dataset<std::int64_t>(g.get(), "id", Where{path, "/particles/id"});
    for (const std::string& name : link_names(g.get(), at)) {
      if (name == "id") continue;
      std::vector<hsize_t> dims;
      CheckpointField f{name, 1, read_dataset<double>(g.get(), name, Where{path, "/particles/" + name}, &dims)};
      f.cols = dims.size() == 2 ? dims[1] : 1;
      if (dims.empty() || dims[0] != c.id.size())
        throw std::runtime_error(fmt::format("checkpoint '{}': /particles/{} does not have {} rows", path, name,
                                             c.id.size()));
      c.fields.push_back(std::move(f));
    }
  }
  {
    const Where at{path, "/state"};
    Handle g = checked(H5Gopen2(file.get(), "state", H5P_DEFAULT), H5Gclose, at, "H5Gopen2");
    for (const std::string& name : link_names(g.get(), at))
      c.state[name] = read_dataset<double>(g.get(), name, Where{path, "/state/" + name});
  }
  // /series: every dataset at any depth, and the double attributes of every object.
  const Where at{path, "/series"};
  Handle series = checked(H5Gopen2(file.get(), "series", H5P_DEFAULT), H5Gclose, at, "H5Gopen2");
  std::vector<std::string> objects{""};
  check(H5Lvisit(series.get(), H5_INDEX_NAME, H5_ITER_INC,
                 [](hid_t, const char* name, const H5L_info_t*, void* op) -> herr_t {
                   static_cast<std::vector<std::string>*>(op)->push_back(name);
                   return 0;
                 },
                 &objects),
        at, "H5Lvisit");
  for (const std::string& name : objects) {
    const Where ot{path, "/series/" + name};
    Handle h = checked(H5Oopen(series.get(), name.empty() ? "." : name.c_str(), H5P_DEFAULT), H5Oclose, ot,
                       "H5Oopen");
    if (H5Iget_type(h.get()) == H5I_DATASET) {
      std::vector<hsize_t> dims;
      SeriesData::Dataset d;
      d.values = read_dataset<double>(series.get(), name, ot, &dims);
      d.cols = dims.size() == 2 ? dims[1] : 0;
      c.series.datasets[name] = std::move(d);
    }
    std::vector<std::string> attributes;
    check(H5Aiterate2(h.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr,
                      [](hid_t, const char* a, const H5A_info_t*, void* op) -> herr_t {
                        static_cast<std::vector<std::string>*>(op)->push_back(a);
                        return 0;
                      },
                      &attributes),
          ot, "H5Aiterate2");
    for (const std::string& a : attributes) c.series.attributes[name][a] = read_attribute<double>(h.get(), a, ot);
  }
  return c;
}

void replace_file(const std::string& from, const std::string& to) {
  const int fd = ::open(from.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    const int err = errno;
    if (fd >= 0) ::close(fd);
    throw std::runtime_error(fmt::format("cannot flush '{}' to the disk: {}", from, std::strerror(err)));
  }
  ::close(fd);
  if (std::rename(from.c_str(), to.c_str()) != 0)
    throw std::runtime_error(fmt::format("cannot rename '{}' to '{}': {}", from, to, std::strerror(errno)));
}

}  // namespace sph::io
