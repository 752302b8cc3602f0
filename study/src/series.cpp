#include "series.hpp"

#include <hdf5.h>

#include <algorithm>

namespace study {
namespace {

struct Quiet {  // HDF5 prints its error stack by default; a missing dataset is not an error here
  H5E_auto2_t f = nullptr;
  void* d = nullptr;
  Quiet() {
    H5Eget_auto2(H5E_DEFAULT, &f, &d);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~Quiet() { H5Eset_auto2(H5E_DEFAULT, f, d); }
};

herr_t add_name(hid_t, const char* name, const H5L_info_t*, void* out) {
  static_cast<std::vector<std::string>*>(out)->push_back(name);
  return 0;
}

}  // namespace

std::optional<std::vector<double>> read_series(const std::string& file, const std::string& path) {
  Quiet q;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return std::nullopt;
  std::optional<std::vector<double>> out;
  if (H5Lexists(f, path.c_str(), H5P_DEFAULT) > 0) {
    const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
    if (d >= 0) {
      const hid_t s = H5Dget_space(d);
      if (H5Sget_simple_extent_ndims(s) == 1) {
        hsize_t n = 0;
        H5Sget_simple_extent_dims(s, &n, nullptr);
        std::vector<double> v(n);
        if (n == 0 || H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) >= 0) out = std::move(v);
      }
      H5Sclose(s);
      H5Dclose(d);
    }
  }
  H5Fclose(f);
  return out;
}

std::optional<Matrix> read_matrix(const std::string& file, const std::string& path) {
  Quiet q;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return std::nullopt;
  std::optional<Matrix> out;
  if (H5Lexists(f, path.c_str(), H5P_DEFAULT) > 0) {
    const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
    if (d >= 0) {
      const hid_t s = H5Dget_space(d);
      if (H5Sget_simple_extent_ndims(s) == 2) {
        hsize_t n[2] = {0, 0};
        H5Sget_simple_extent_dims(s, n, nullptr);
        Matrix m;
        m.rows = n[0];
        m.cols = n[1];
        m.values.resize(n[0] * n[1]);
        if (m.values.empty() || H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, m.values.data()) >= 0)
          out = std::move(m);
      }
      H5Sclose(s);
      H5Dclose(d);
    }
  }
  H5Fclose(f);
  return out;
}

std::optional<std::vector<double>> read_attribute(const std::string& file, const std::string& object,
                                                  const std::string& name) {
  Quiet q;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return std::nullopt;
  std::optional<std::vector<double>> out;
  if (H5Lexists(f, object.c_str(), H5P_DEFAULT) > 0 && H5Aexists_by_name(f, object.c_str(), name.c_str(), H5P_DEFAULT) > 0) {
    const hid_t a = H5Aopen_by_name(f, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
    if (a >= 0) {
      const hid_t s = H5Aget_space(a);
      const hssize_t n = H5Sget_simple_extent_npoints(s);
      if (n >= 0) {
        std::vector<double> v(static_cast<std::size_t>(n));
        if (v.empty() || H5Aread(a, H5T_NATIVE_DOUBLE, v.data()) >= 0) out = std::move(v);
      }
      H5Sclose(s);
      H5Aclose(a);
    }
  }
  H5Fclose(f);
  return out;
}

std::vector<std::string> list_group(const std::string& file, const std::string& group) {
  Quiet q;
  std::vector<std::string> names;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return names;
  if (H5Lexists(f, group.c_str(), H5P_DEFAULT) > 0) {
    const hid_t g = H5Gopen2(f, group.c_str(), H5P_DEFAULT);
    if (g >= 0) {
      H5Literate(g, H5_INDEX_NAME, H5_ITER_INC, nullptr, add_name, &names);
      H5Gclose(g);
    }
  }
  H5Fclose(f);
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace study
