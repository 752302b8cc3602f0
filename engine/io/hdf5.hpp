#pragma once
// HDF5 plumbing shared by the writers of engine/io (not a public header: users include
// io/output.hpp): HDF5's own error printing silenced, every failure an exception naming the
// file, the object and the call; RAII handles; property lists; whole datasets and attributes.
#include <hdf5.h>

#include <fmt/format.h>

#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace sph::io::detail {

// Turn off HDF5's own printing of the error stack; failures become exceptions instead.
void silence_hdf5();

// Throws std::runtime_error with the file, the object, the call and HDF5's error stack.
[[noreturn]] void throw_hdf5(std::string_view file, std::string_view object, std::string_view call);

// Which file and object an HDF5 call works on, for the error message.
struct Where {
  std::string_view file;
  std::string_view object;
};

void check(herr_t status, const Where& where, std::string_view call);

class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer close) : id_(id), close_(close) {}
  Handle(Handle&& other) noexcept
      : id_(std::exchange(other.id_, H5I_INVALID_HID)), close_(other.close_) {}
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = std::exchange(other.id_, H5I_INVALID_HID);
      close_ = other.close_;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }

  // Closes quietly: used on the destructor and unwinding paths, which must not throw.
  void reset() noexcept {
    if (id_ >= 0 && close_ != nullptr && close_(id_) < 0) H5Eclear2(H5E_DEFAULT);
    id_ = H5I_INVALID_HID;
  }
  // Closes and reports failure (a failed H5Fclose can mean data did not reach the disk).
  void close(const Where& where, std::string_view call) {
    const hid_t id = std::exchange(id_, H5I_INVALID_HID);
    if (id >= 0 && close_ != nullptr) check(close_(id), where, call);
  }
  hid_t get() const { return id_; }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer close_ = nullptr;
};

Handle checked(hid_t id, Handle::Closer close, const Where& where, std::string_view call);

// File access properties: serial (sec2) access, or the MPI-IO driver over the ranks of
// `mpi_comm` (an MPI_Comm*, handed over by the parallel layer) for collective files.
Handle file_access(const Where& where, const void* mpi_comm = nullptr);

Handle create_file(const std::string& path, hid_t fapl);

// Link creation properties that create missing intermediate groups ("gauges/g1/depth").
Handle intermediate_groups(const Where& where);

Handle simple_space(std::initializer_list<hsize_t> dims, const Where& where);

// Rows [offset, offset + n) of a (total x cols) dataset (1-D when cols = 1): written
// collectively by every rank with a collective transfer list, or all of it (offset 0, n = total)
// by one process with H5P_DEFAULT.
void write_rows(hid_t parent, const std::string& name, hid_t file_type, hid_t mem_type, const void* data,
                hsize_t total, hsize_t cols, hsize_t offset, hsize_t n, hid_t dxpl, const Where& where);

// Creates or replaces an attribute: `count` values in a 1-D dataspace, or one scalar.
void write_attribute(hid_t object, const std::string& name, hid_t file_type, hid_t mem_type,
                     const void* data, hsize_t count, bool scalar, const Where& where);

void write_string_attribute(hid_t object, const std::string& name, const std::string& text,
                            const Where& where);

// "/a/b" and "a/b" name the same object; the key in our tables is the form without '/'.
std::string normalise(const std::string& path);

// Reading back (particles.h5 on a restart, checkpoint.h5).

Handle open_dataset(hid_t parent, const std::string& name, const Where& where);

std::vector<hsize_t> dataset_dims(hid_t dset, const Where& where);

// A whole dataset in the memory type (double or int64).
template <class T>
std::vector<T> read_dataset(hid_t parent, const std::string& name, const Where& where,
                            std::vector<hsize_t>* dims_out = nullptr) {
  Handle d = open_dataset(parent, name, where);
  const std::vector<hsize_t> dims = dataset_dims(d.get(), where);
  hsize_t n = 1;
  for (const hsize_t x : dims) n *= x;
  std::vector<T> out(n);
  const hid_t mem = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT64;
  if (n > 0) check(H5Dread(d.get(), mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), where, "H5Dread");
  if (dims_out) *dims_out = dims;
  return out;
}

template <class T>
std::vector<T> read_attribute(hid_t object, const std::string& name, const Where& where) {
  Handle a = checked(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose, where,
                     fmt::format("H5Aopen('{}')", name));
  Handle space = checked(H5Aget_space(a.get()), H5Sclose, where, "H5Aget_space");
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0) throw_hdf5(where.file, where.object, "H5Sget_simple_extent_npoints");
  std::vector<T> out(static_cast<std::size_t>(n));
  const hid_t mem = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT64;
  if (n > 0) check(H5Aread(a.get(), mem, out.data()), where, fmt::format("H5Aread('{}')", name));
  return out;
}

std::string read_string_attribute(hid_t object, const std::string& name, const Where& where);

// The names of the links directly under `group` (name order).
std::vector<std::string> link_names(hid_t group, const Where& where);

// An XDMF 3 document around its grids (each indented by four spaces inside <Domain>).
inline std::string xdmf_document(const std::string& grids) {
  return "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
         "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n  <Domain>\n" +
         grids + "  </Domain>\n</Xdmf>\n";
}

}  // namespace sph::io::detail
