#pragma once
// Reading series.h5 back for the report's plots: 1-D datasets of doubles, by path.
#include <optional>
#include <string>
#include <vector>

namespace study {

// The dataset at `path` ("time", "flow_planes/p1/rate"); nullopt when the file or the
// dataset is missing or not 1-D.
std::optional<std::vector<double>> read_series(const std::string& file, const std::string& path);

// Names of the members of a group ("flow_planes" -> {"p1", "p2"}), sorted; empty when absent.
std::vector<std::string> list_group(const std::string& file, const std::string& group);

}  // namespace study
