// HDF5 plumbing shared by the writers of engine/io.
#include "io/hdf5.hpp"

#include <algorithm>
#include <stdexcept>

namespace sph::io::detail {
namespace {

herr_t collect_error(unsigned n, const H5E_error2_t* err, void* data) {
  auto* out = static_cast<std::string*>(data);
  if (n > 0) out->append(": ");
  std::string_view desc = err->desc != nullptr && err->desc[0] != '\0' ? err->desc : err->func_name;
  for (const char c : desc) out->push_back(c == '\n' || c == '\r' ? ' ' : c);  // one line
  return 0;
}

// The current HDF5 error stack as one line, outermost call first; clears the stack.
std::string hdf5_error_stack() {
  std::string text;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collect_error, &text);
  H5Eclear2(H5E_DEFAULT);
  return text;
}

}  // namespace

void silence_hdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

[[noreturn]] void throw_hdf5(std::string_view file, std::string_view object,
                             std::string_view call) {
  const std::string stack = hdf5_error_stack();
  throw std::runtime_error(fmt::format("HDF5 error in file '{}', object '{}': {} failed{}{}",
                                       file, object, call, stack.empty() ? "" : ": ", stack));
}

void check(herr_t status, const Where& where, std::string_view call) {
  if (status < 0) throw_hdf5(where.file, where.object, call);
}

Handle checked(hid_t id, Handle::Closer close, const Where& where, std::string_view call) {
  if (id < 0) throw_hdf5(where.file, where.object, call);
  return Handle(id, close);
}

// File access properties: serial (sec2) access, or the MPI-IO driver over the ranks of
// `mpi_comm` (an MPI_Comm*, handed over by the parallel layer) for collective files.
Handle file_access(const Where& where, const void* mpi_comm) {
  Handle fapl = checked(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, where, "H5Pcreate(file access)");
  if (mpi_comm) {
#ifdef H5_HAVE_PARALLEL
    check(H5Pset_fapl_mpio(fapl.get(), *static_cast<const MPI_Comm*>(mpi_comm), MPI_INFO_NULL), where,
          "H5Pset_fapl_mpio");
#else
    throw std::runtime_error(fmt::format("'{}': this HDF5 has no parallel (MPI-IO) support", where.file));
#endif
  }
  // 1.8 object headers: allows attributes larger than 64 KiB (dense attribute storage).
  check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V110), where,
        "H5Pset_libver_bounds");
  return fapl;
}

Handle create_file(const std::string& path, hid_t fapl) {
  const Where where{path, "/"};
  return checked(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl), H5Fclose, where,
                 "H5Fcreate");
}

// Link creation properties that create missing intermediate groups ("gauges/g1/depth").
Handle intermediate_groups(const Where& where) {
  Handle lcpl = checked(H5Pcreate(H5P_LINK_CREATE), H5Pclose, where, "H5Pcreate(link create)");
  check(H5Pset_create_intermediate_group(lcpl.get(), 1), where,
        "H5Pset_create_intermediate_group");
  return lcpl;
}

Handle simple_space(std::initializer_list<hsize_t> dims, const Where& where) {
  const std::vector<hsize_t> d(dims);
  return checked(H5Screate_simple(static_cast<int>(d.size()), d.data(), nullptr), H5Sclose, where,
                 "H5Screate_simple");
}

// Creates or replaces an attribute: `count` values in a 1-D dataspace, or one scalar.
void write_attribute(hid_t object, const std::string& name, hid_t file_type, hid_t mem_type,
                     const void* data, hsize_t count, bool scalar, const Where& where) {
  const htri_t exists = H5Aexists(object, name.c_str());
  if (exists < 0) throw_hdf5(where.file, where.object, fmt::format("H5Aexists('{}')", name));
  if (exists > 0) {
    check(H5Adelete(object, name.c_str()), where, fmt::format("H5Adelete('{}')", name));
  }
  Handle space = scalar ? checked(H5Screate(H5S_SCALAR), H5Sclose, where, "H5Screate")
                        : simple_space({count}, where);
  Handle attr = checked(H5Acreate2(object, name.c_str(), file_type, space.get(), H5P_DEFAULT,
                                   H5P_DEFAULT),
                        H5Aclose, where, fmt::format("H5Acreate2('{}')", name));
  if (scalar || count > 0) {
    check(H5Awrite(attr.get(), mem_type, data), where, fmt::format("H5Awrite('{}')", name));
  }
  attr.close(where, "H5Aclose");
}

// "/a/b" and "a/b" name the same object; the key in our tables is the form without '/'.
std::string normalise(const std::string& path) {
  std::size_t start = 0;
  while (start < path.size() && path[start] == '/') ++start;
  return path.substr(start);
}

// Reading back (particles.h5 on a restart, checkpoint.h5).

Handle open_dataset(hid_t parent, const std::string& name, const Where& where) {
  return checked(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, where, "H5Dopen2");
}

std::vector<hsize_t> dataset_dims(hid_t dset, const Where& where) {
  Handle space = checked(H5Dget_space(dset), H5Sclose, where, "H5Dget_space");
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) throw_hdf5(where.file, where.object, "H5Sget_simple_extent_ndims");
  std::vector<hsize_t> dims(rank);
  if (rank > 0) check(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr), where, "H5Sget_simple_extent_dims");
  return dims;
}

void write_string_attribute(hid_t object, const std::string& name, const std::string& text,
                            const Where& where) {
  Handle type = checked(H5Tcopy(H5T_C_S1), H5Tclose, where, "H5Tcopy");
  check(H5Tset_size(type.get(), std::max<std::size_t>(1, text.size())), where, "H5Tset_size");
  const std::string padded = text.empty() ? std::string(1, '\0') : text;
  write_attribute(object, name, type.get(), type.get(), padded.data(), 1, true, where);
}

std::string read_string_attribute(hid_t object, const std::string& name, const Where& where) {
  Handle a = checked(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose, where,
                     fmt::format("H5Aopen('{}')", name));
  Handle type = checked(H5Aget_type(a.get()), H5Tclose, where, "H5Aget_type");
  const std::size_t size = H5Tget_size(type.get());
  std::string out(size, '\0');
  check(H5Aread(a.get(), type.get(), out.data()), where, fmt::format("H5Aread('{}')", name));
  while (!out.empty() && out.back() == '\0') out.pop_back();
  return out;
}

// The names of the links directly under `group` (name order).
std::vector<std::string> link_names(hid_t group, const Where& where) {
  std::vector<std::string> names;
  check(H5Literate(group, H5_INDEX_NAME, H5_ITER_INC, nullptr,
                   [](hid_t, const char* name, const H5L_info_t*, void* op) -> herr_t {
                     static_cast<std::vector<std::string>*>(op)->push_back(name);
                     return 0;
                   },
                   &names),
        where, "H5Literate");
  return names;
}

// Rows [offset, offset + n) of a (total x cols) dataset, written collectively by every rank.
void write_rows(hid_t parent, const std::string& name, hid_t file_type, hid_t mem_type, const void* data,
                hsize_t total, hsize_t cols, hsize_t offset, hsize_t n, hid_t dxpl, const Where& where) {
  const hsize_t dims[2] = {total, cols};
  const int rank = cols == 1 ? 1 : 2;
  Handle space = checked(H5Screate_simple(rank, dims, nullptr), H5Sclose, where, "H5Screate_simple");
  Handle dset = checked(H5Dcreate2(parent, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT,
                                   H5P_DEFAULT),
                        H5Dclose, where, "H5Dcreate2");
  const hsize_t start[2] = {offset, 0}, count[2] = {n, cols};
  if (n > 0) {
    check(H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr), where,
          "H5Sselect_hyperslab");
  } else {
    check(H5Sselect_none(space.get()), where, "H5Sselect_none");
  }
  const hsize_t mem_dims[1] = {n * cols};
  Handle mem = checked(H5Screate_simple(1, mem_dims, nullptr), H5Sclose, where, "H5Screate_simple");
  if (n == 0) check(H5Sselect_none(mem.get()), where, "H5Sselect_none");
  check(H5Dwrite(dset.get(), mem_type, mem.get(), space.get(), dxpl, data), where, "H5Dwrite");
  dset.close(where, "H5Dclose");
}

}  // namespace sph::io::detail
