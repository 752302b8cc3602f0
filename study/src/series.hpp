#pragma once
// Reading series.h5 back for the report's plots: 1-D datasets of doubles, by path.
#include <optional>
#include <string>
#include <vector>

namespace study {

// The dataset at `path` ("time", "flow_planes/p1/rate"); nullopt when the file or the
// dataset is missing or not 1-D.
std::optional<std::vector<double>> read_series(const std::string& file, const std::string& path);

// A 2-D dataset (samples x points, "structures/row1.b1/pressure"), row-major; nullopt when the
// file or the dataset is missing or not 2-D.
struct Matrix {
  std::size_t rows = 0, cols = 0;
  std::vector<double> values;  // rows * cols
  double at(std::size_t r, std::size_t c) const { return values[r * cols + c]; }
};
std::optional<Matrix> read_matrix(const std::string& file, const std::string& path);

// A numeric attribute of a dataset or group ("points_xyz_m"), flattened; nullopt when absent.
std::optional<std::vector<double>> read_attribute(const std::string& file, const std::string& object,
                                                  const std::string& name);

// Names of the members of a group ("flow_planes" -> {"p1", "p2"}), sorted; empty when absent.
std::vector<std::string> list_group(const std::string& file, const std::string& group);

}  // namespace study
