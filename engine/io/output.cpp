#include "io/output.hpp"

#include <hdf5.h>

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <initializer_list>
#include <map>
#include <set>
#include <string>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

namespace sph::io {
namespace {

// ---------------------------------------------------------------------------------------------
// HDF5 plumbing: quiet error stack, error messages, RAII handles, property lists.

// Turn off HDF5's own printing of the error stack; failures become exceptions instead.
void silence_hdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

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

[[noreturn]] void throw_hdf5(std::string_view file, std::string_view object,
                             std::string_view call) {
  const std::string stack = hdf5_error_stack();
  throw std::runtime_error(fmt::format("HDF5 error in file '{}', object '{}': {} failed{}{}",
                                       file, object, call, stack.empty() ? "" : ": ", stack));
}

// Which file and object an HDF5 call works on, for the error message.
struct Where {
  std::string_view file;
  std::string_view object;
};

void check(herr_t status, const Where& where, std::string_view call) {
  if (status < 0) throw_hdf5(where.file, where.object, call);
}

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

Handle checked(hid_t id, Handle::Closer close, const Where& where, std::string_view call) {
  if (id < 0) throw_hdf5(where.file, where.object, call);
  return Handle(id, close);
}

// File access properties: serial (sec2) access, or the MPI-IO driver over the ranks of
// `mpi_comm` (an MPI_Comm*, handed over by the parallel layer) for collective files.
Handle file_access(const Where& where, const void* mpi_comm = nullptr) {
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

// Writes a dataset of doubles with the given shape (contiguous, not extendible).
void write_fixed(hid_t parent, const std::string& name, std::initializer_list<hsize_t> dims,
                 const double* data, hid_t dxpl, const Where& where) {
  Handle space = simple_space(dims, where);
  Handle dset = checked(H5Dcreate2(parent, name.c_str(), H5T_IEEE_F64LE, space.get(),
                                   H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                        H5Dclose, where, "H5Dcreate2");
  hsize_t count = 1;
  for (hsize_t d : dims) count *= d;
  if (count > 0) {
    check(H5Dwrite(dset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, dxpl, data), where,
          "H5Dwrite");
  }
  dset.close(where, "H5Dclose");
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

// ---------------------------------------------------------------------------------------------
// Text output helpers.

std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\b': out += "\\b"; break;
      case '\t': out += "\\t"; break;
      case '\n': out += "\\n"; break;
      case '\f': out += "\\f"; break;
      case '\r': out += "\\r"; break;
      default:
        if (u < 0x20 || u == 0x7f) {
          out += fmt::format("\\u{:04X}", static_cast<unsigned>(u));
        } else {
          out += c;  // UTF-8 passes through unchanged
        }
    }
  }
  out += '"';
  return out;
}

// Shortest round-trip form; a value that prints like an integer ("100") gets ".0" so that TOML
// still reads it as a float.
std::string toml_double(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

bool bare_key_char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-';
}

// A dotted key of bare parts: "gauge.g1.max_depth_m".
bool valid_dotted_key(std::string_view key) {
  if (key.empty() || key.front() == '.' || key.back() == '.') return false;
  char prev = '\0';
  for (const char c : key) {
    if (c == '.') {
      if (prev == '.') return false;
    } else if (!bare_key_char(c)) {
      return false;
    }
    prev = c;
  }
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// SeriesWriter

struct SeriesWriter::Impl {
  struct Series {
    Handle dset;
    hsize_t rows = 0;
    hsize_t cols = 0;  // 0 for a 1-D dataset
  };

  std::string path;
  Handle file;
  Handle lcpl;                  // creates intermediate groups
  hid_t dxpl = H5P_DEFAULT;     // data transfer properties (collective I/O later)
  std::map<std::string, Series> series;
  SeriesData data;  // everything written, for checkpoints

  Series& open(const std::string& name, hsize_t cols) {
    const auto it = series.find(name);
    const Where where{path, name};
    if (it != series.end()) {
      if (it->second.cols != cols) {
        throw std::invalid_argument(
            it->second.cols == 0
                ? fmt::format("file '{}', dataset '{}': is 1-D, cannot append a row of {}", path,
                              name, cols)
                : fmt::format("file '{}', dataset '{}': rows have length {}, got {}", path, name,
                              it->second.cols, cols));
      }
      return it->second;
    }
    constexpr hsize_t chunk_rows = 256;
    const int rank = cols == 0 ? 1 : 2;
    const hsize_t dims[2] = {0, cols};
    const hsize_t maxdims[2] = {H5S_UNLIMITED, cols};
    // A 2-D chunk keeps about chunk_rows * 8 bytes per lattice point, capped at ~1 MiB.
    const hsize_t rows_per_chunk =
        cols == 0 ? chunk_rows : std::max<hsize_t>(1, std::min<hsize_t>(chunk_rows, 131072 / cols));
    const hsize_t chunk[2] = {rows_per_chunk, cols};
    Handle space = checked(H5Screate_simple(rank, dims, maxdims), H5Sclose, where,
                           "H5Screate_simple");
    Handle dcpl = checked(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, where, "H5Pcreate");
    check(H5Pset_chunk(dcpl.get(), rank, chunk), where, "H5Pset_chunk");
    Handle dset = checked(H5Dcreate2(file.get(), name.c_str(), H5T_IEEE_F64LE, space.get(),
                                     lcpl.get(), dcpl.get(), H5P_DEFAULT),
                          H5Dclose, where, "H5Dcreate2");
    return series.emplace(name, Series{std::move(dset), 0, cols}).first->second;
  }

  // Grows the dataset by `n` rows (values for a 1-D dataset) and writes them.
  void append(const std::string& name, const double* values, hsize_t cols, hsize_t n = 1) {
    Series& s = open(name, cols);
    const Where where{path, name};
    const hsize_t new_dims[2] = {s.rows + n, cols};
    check(H5Dset_extent(s.dset.get(), new_dims), where, "H5Dset_extent");
    Handle file_space = checked(H5Dget_space(s.dset.get()), H5Sclose, where, "H5Dget_space");
    const hsize_t start[2] = {s.rows, 0};
    const hsize_t count[2] = {n, cols};
    check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr),
          where, "H5Sselect_hyperslab");
    const hsize_t mem_dims[1] = {n * (cols == 0 ? 1 : cols)};
    Handle mem_space = checked(H5Screate_simple(1, mem_dims, nullptr), H5Sclose, where,
                               "H5Screate_simple");
    check(H5Dwrite(s.dset.get(), H5T_NATIVE_DOUBLE, mem_space.get(), file_space.get(), dxpl,
                   values),
          where, "H5Dwrite");
    s.rows += n;
    SeriesData::Dataset& d = data.datasets[name];
    d.cols = cols;
    d.values.insert(d.values.end(), values, values + mem_dims[0]);
  }
};

SeriesWriter::SeriesWriter(const std::string& path, const SeriesData& start)
    : impl_(std::make_unique<Impl>()) {
  silence_hdf5();
  impl_->path = path;
  const Where where{path, "/"};
  Handle fapl = file_access(where);
  impl_->file = create_file(path, fapl.get());
  impl_->lcpl = intermediate_groups(where);
  for (const auto& [name, d] : start.datasets) {
    const hsize_t width = d.cols == 0 ? 1 : d.cols;
    if (d.values.empty() || d.values.size() % width != 0) {
      throw std::invalid_argument(fmt::format("file '{}', dataset '{}': {} values do not make rows of {}",
                                              path, name, d.values.size(), width));
    }
    impl_->append(normalise(name), d.values.data(), d.cols, d.values.size() / width);
  }
  for (const auto& [object, attributes] : start.attributes)
    for (const auto& [name, values] : attributes) set_attribute(object, name, values);
}

const SeriesData& SeriesWriter::data() const { return impl_->data; }

SeriesWriter::~SeriesWriter() {
  // Datasets first, then the file; Handle::reset never throws.
  impl_->series.clear();
  impl_->lcpl.reset();
  impl_->file.reset();
}

void SeriesWriter::append(const std::string& dataset, double value) {
  impl_->append(normalise(dataset), &value, 0);
}

void SeriesWriter::append_row(const std::string& dataset, std::span<const double> row) {
  const std::string name = normalise(dataset);
  if (row.empty()) {
    throw std::invalid_argument(
        fmt::format("file '{}', dataset '{}': cannot append an empty row", impl_->path, name));
  }
  impl_->append(name, row.data(), row.size());
}

void SeriesWriter::set_attribute(const std::string& object, const std::string& name,
                                 std::span<const double> values) {
  const std::string obj = object.empty() ? "/" : object;
  const Where where{impl_->path, obj};
  Handle h = checked(H5Oopen(impl_->file.get(), obj.c_str(), H5P_DEFAULT), H5Oclose, where,
                     "H5Oopen");
  write_attribute(h.get(), name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, values.data(), values.size(),
                  false, where);
  impl_->data.attributes[normalise(object)][name].assign(values.begin(), values.end());
}

void SeriesWriter::flush() {
  check(H5Fflush(impl_->file.get(), H5F_SCOPE_GLOBAL), Where{impl_->path, "/"}, "H5Fflush");
}

// ---------------------------------------------------------------------------------------------
// SnapshotWriter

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
  out += "<?xml version=\"1.0\" ?>\n";
  out += "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n";
  out += "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n";
  out += "  <Domain>\n";
  out += "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  const auto data_item = [&](const std::string& group, std::string_view field, std::size_t n,
                             int components) {
    const std::string dims =
        components == 1 ? fmt::format("{}", n) : fmt::format("{} {}", n, components);
    return fmt::format(
        "          <DataItem Dimensions=\"{}\" NumberType=\"Float\" Precision=\"8\" "
        "Format=\"HDF\">{}:/{}/{}</DataItem>\n",
        dims, h5_name, group, field);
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
        {"velocity", 3}, {"density", 1}, {"pressure", 1}, {"strain_rate", 1}};
    for (const auto& [field, components] : fields) {
      out += fmt::format(
          "        <Attribute Name=\"{}\" AttributeType=\"{}\" Center=\"Node\">\n", field,
          components == 3 ? "Vector" : "Scalar");
      out += data_item(s.group, field, s.n, components);
      out += "        </Attribute>\n";
    }
    out += "      </Grid>\n";
  }
  out += "    </Grid>\n";
  out += "  </Domain>\n";
  out += "</Xdmf>\n";
  return out;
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

namespace {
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
}  // namespace

void SnapshotWriter::write_collective(double time, std::int64_t step, const ParticleFields& fields,
                                      std::span<const std::int64_t> ids, std::uint64_t offset,
                                      std::uint64_t total) {
  if (!impl_->parallel) {
    throw std::logic_error("SnapshotWriter::write_collective on a serial file");
  }
  const std::string& path = impl_->h5_path;
  const std::size_t n = ids.size();
  if (fields.position.size() != 3 * n || fields.velocity.size() != 3 * n || fields.density.size() != n ||
      fields.pressure.size() != n || fields.strain_rate.size() != n || offset + n > total) {
    throw std::invalid_argument(fmt::format("collective snapshot in '{}': fields do not match {} ids", path, n));
  }
  const std::string group = fmt::format("step_{:09d}", step);
  if (step < 0 || !std::isfinite(time) || impl_->steps.contains(step)) {
    throw std::invalid_argument(fmt::format("collective snapshot '{}' in '{}': bad or repeated step or time", group, path));
  }
  const std::string object = "/" + group;
  const Where where{path, object};
  // Metadata calls are collective: every rank makes them with the same arguments.
  Handle g = checked(H5Gcreate2(impl_->file.get(), group.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                     H5Gclose, where, "H5Gcreate2");
  const hid_t dxpl = impl_->collective_dxpl.get();
  const auto field = [&](const char* name, hsize_t cols, std::span<const double> values) {
    write_rows(g.get(), name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, values.data(), total, cols, offset, n, dxpl,
               Where{path, object + "/" + name});
  };
  field("position", 3, fields.position);
  field("velocity", 3, fields.velocity);
  field("density", 1, fields.density);
  field("pressure", 1, fields.pressure);
  field("strain_rate", 1, fields.strain_rate);
  write_rows(g.get(), "id", H5T_STD_I64LE, H5T_NATIVE_INT64, ids.data(), total, 1, offset, n, dxpl,
             Where{path, object + "/id"});
  impl_->grow_connectivity(total);
  write_attribute(g.get(), "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &time, 1, true, where);
  write_attribute(g.get(), "step", H5T_STD_I64LE, H5T_NATIVE_INT64, &step, 1, true, where);
  g.close(where, "H5Gclose");
  check(H5Fflush(impl_->file.get(), H5F_SCOPE_GLOBAL), where, "H5Fflush");
  impl_->snapshots.push_back({time, group, static_cast<std::size_t>(total)});
  impl_->steps.insert(step);
  if (impl_->rank == 0) write_text_file(impl_->xdmf_path, impl_->xdmf());
}

void SnapshotWriter::write(double time, std::int64_t step, const ParticleFields& fields) {
  const std::string& path = impl_->h5_path;
  if (step < 0) {
    throw std::invalid_argument(fmt::format("snapshot in '{}': negative step {}", path, step));
  }
  const std::string group = fmt::format("step_{:09d}", step);
  if (!std::isfinite(time)) {
    throw std::invalid_argument(
        fmt::format("snapshot '{}' in '{}': time is not finite ({})", group, path, time));
  }
  if (impl_->steps.contains(step)) {
    throw std::invalid_argument(
        fmt::format("snapshot '{}' in '{}': step written twice", group, path));
  }
  if (fields.position.size() % 3 != 0) {
    throw std::invalid_argument(fmt::format(
        "snapshot '{}' in '{}': position has {} values, not a multiple of 3", group, path,
        fields.position.size()));
  }
  const std::size_t n = fields.position.size() / 3;
  const std::pair<std::string_view, std::span<const double>> sizes[] = {
      {"velocity", fields.velocity}, {"density", fields.density}, {"pressure", fields.pressure},
      {"strain_rate", fields.strain_rate}};
  for (const auto& [field, values] : sizes) {
    const std::size_t expected = field == "velocity" ? 3 * n : n;
    if (values.size() != expected) {
      throw std::invalid_argument(
          fmt::format("snapshot '{}' in '{}': {} has {} values, expected {} for {} particles",
                      group, path, field, values.size(), expected, n));
    }
  }

  const std::string object = "/" + group;
  const Where where{path, object};
  Handle g = checked(H5Gcreate2(impl_->file.get(), group.c_str(), H5P_DEFAULT, H5P_DEFAULT,
                                H5P_DEFAULT),
                     H5Gclose, where, "H5Gcreate2");
  const auto field = [&](const char* name, std::initializer_list<hsize_t> dims,
                         std::span<const double> values) {
    const std::string full = object + "/" + name;
    write_fixed(g.get(), name, dims, values.data(), impl_->dxpl, Where{path, full});
  };
  field("position", {n, 3}, fields.position);
  field("velocity", {n, 3}, fields.velocity);
  field("density", {n}, fields.density);
  field("pressure", {n}, fields.pressure);
  field("strain_rate", {n}, fields.strain_rate);
  impl_->grow_connectivity(n);
  write_attribute(g.get(), "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &time, 1, true, where);
  write_attribute(g.get(), "step", H5T_STD_I64LE, H5T_NATIVE_INT64, &step, 1, true, where);
  g.close(where, "H5Gclose");
  // The h5 file must hold the data before the XDMF file points to it.
  check(H5Fflush(impl_->file.get(), H5F_SCOPE_GLOBAL), where, "H5Fflush");

  impl_->snapshots.push_back({time, group, n});
  impl_->steps.insert(step);
  write_text_file(impl_->xdmf_path, impl_->xdmf());
}

// ---------------------------------------------------------------------------------------------
// summary.toml and text files

void write_summary(const std::string& path, const std::vector<SummaryEntry>& entries) {
  std::set<std::string_view> keys;
  for (const SummaryEntry& e : entries) {
    if (!valid_dotted_key(e.key)) {
      throw std::invalid_argument(fmt::format(
          "summary '{}': key '{}' is not a dotted key of [A-Za-z0-9_-] parts", path, e.key));
    }
    if (!keys.insert(e.key).second) {
      throw std::invalid_argument(fmt::format("summary '{}': duplicate key '{}'", path, e.key));
    }
  }
  // "a.b = 1" and "a.b.c = 2" cannot both hold: a.b would be a value and a table.
  for (const std::string_view key : keys) {
    for (std::size_t dot = key.find('.'); dot != std::string_view::npos;
         dot = key.find('.', dot + 1)) {
      if (keys.contains(key.substr(0, dot))) {
        throw std::invalid_argument(fmt::format("summary '{}': key '{}' is both a value and "
                                                "a table (prefix of '{}')",
                                                path, key.substr(0, dot), key));
      }
    }
  }

  std::string text;
  for (const SummaryEntry& e : entries) {
    const std::string value = std::visit(
        [&](const auto& v) -> std::string {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, double>) {
            if (!std::isfinite(v)) {
              throw std::invalid_argument(fmt::format(
                  "summary '{}': key '{}' is not a finite number ({})", path, e.key, v));
            }
            return toml_double(v);
          } else if constexpr (std::is_same_v<T, bool>) {
            return v ? "true" : "false";
          } else if constexpr (std::is_same_v<T, std::string>) {
            return toml_string(v);
          } else {
            return fmt::format("{}", v);
          }
        },
        e.value);
    text += fmt::format("{} = {}\n", e.key, value);
  }
  write_text_file(path, text);
}

void write_text_file(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  const auto fail = [&](std::string_view what, int err) {
    std::remove(tmp.c_str());
    throw std::runtime_error(
        fmt::format("cannot write '{}': {} of '{}' failed: {}", path, what, tmp,
                    std::strerror(err)));
  };
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) fail("open", errno);
  if (std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fflush(f) != 0 ||
      ::fsync(fileno(f)) != 0) {
    const int err = errno;
    std::fclose(f);
    fail("write", err);
  }
  if (std::fclose(f) != 0) fail("close", errno);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) fail("rename", errno);
}

// ---------------------------------------------------------------------------------------------
// checkpoint.h5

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
constexpr std::int64_t checkpoint_format = 3;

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
