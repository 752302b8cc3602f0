// series.h5: 1-D and 2-D datasets that grow by one sample (row) per output. The caller flushes
// after each complete sample: what is on the disk is then a whole HDF5 file whose datasets all
// end at that sample. Until the next flush the file's metadata (a few kB per dataset) stays in
// HDF5's metadata cache (2 MB), and raw data written meanwhile lands past the extents that the
// disk's metadata records, so a process killed between two flushes leaves the file as it was
// at the last one (tests: kill -9 of a serial and of a 2-rank run).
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

namespace sph::io {

using namespace detail;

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
  flush();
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

}  // namespace sph::io
