// boundary.h5 and its Xdmf grid: the fixed virtual particles, written once by one process.
#include "io/hdf5.hpp"
#include "io/output.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

namespace sph::io {

using namespace detail;

namespace {

// One Uniform Polyvertex grid whose topology is /connectivity (ParaView's Xdmf3 readers draw no
// cells without explicit connectivity, as for particles.xdmf).
std::string boundary_xdmf(std::size_t n, const std::vector<std::string>& names) {
  static constexpr std::string_view h5 = "boundary.h5";  // relative: the run folder moves
  std::string out;
  out += "    <Grid Name=\"boundary\" GridType=\"Uniform\">\n";
  out += "      <!-- structure:";
  for (std::size_t k = 0; k < names.size(); ++k) out += fmt::format(" {} {}{}", k, names[k], k + 1 < names.size() ? "," : "");
  out += " -->\n";
  out += fmt::format("      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" NodesPerElement=\"1\"", n);
  if (n == 0) {
    out += "/>\n";
  } else {
    out += fmt::format(">\n        <DataItem Dimensions=\"{}\" NumberType=\"Int\" Precision=\"8\" "
                       "Format=\"HDF\">{}:/connectivity</DataItem>\n      </Topology>\n", n, h5);
  }
  out += "      <Geometry GeometryType=\"XYZ\">\n";
  out += fmt::format("        <DataItem Dimensions=\"{} 3\" NumberType=\"Float\" Precision=\"8\" "
                     "Format=\"HDF\">{}:/position</DataItem>\n", n, h5);
  out += "      </Geometry>\n";
  out += "      <Attribute Name=\"structure\" AttributeType=\"Scalar\" Center=\"Node\">\n";
  out += fmt::format("        <DataItem Dimensions=\"{}\" NumberType=\"Int\" Precision=\"4\" "
                     "Format=\"HDF\">{}:/structure</DataItem>\n", n, h5);
  out += "      </Attribute>\n";
  out += "    </Grid>\n";
  return xdmf_document(out);
}

}  // namespace

void write_boundary(const std::string& dir, const BoundaryParticles& b) {
  const std::string h5_path = (std::filesystem::path(dir) / "boundary.h5").string();
  const std::size_t n = b.structure.size();
  if (b.position.size() != 3 * n)
    throw std::invalid_argument(fmt::format("'{}': {} positions for {} particles", h5_path, b.position.size(), n));
  for (const std::int32_t s : b.structure)
    if (s < 0 || static_cast<std::size_t>(s) >= b.names.size())
      throw std::invalid_argument(fmt::format("'{}': structure index {} outside the {} names", h5_path, s,
                                              b.names.size()));
  silence_hdf5();
  const Where root{h5_path, "/"};
  Handle fapl = file_access(root);
  Handle file = create_file(h5_path, fapl.get());
  write_rows(file.get(), "position", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, b.position.data(), n, 3, 0, n,
             H5P_DEFAULT, Where{h5_path, "/position"});
  const Where sw{h5_path, "/structure"};
  write_rows(file.get(), "structure", H5T_STD_I32LE, H5T_NATIVE_INT32, b.structure.data(), n, 1, 0, n,
             H5P_DEFAULT, sw);
  std::vector<std::int64_t> connectivity(n);
  std::iota(connectivity.begin(), connectivity.end(), std::int64_t{0});
  write_rows(file.get(), "connectivity", H5T_STD_I64LE, H5T_NATIVE_INT64, connectivity.data(), n, 1, 0, n,
             H5P_DEFAULT, Where{h5_path, "/connectivity"});
  {
    Handle d = open_dataset(file.get(), "structure", sw);
    const std::int64_t count = static_cast<std::int64_t>(b.names.size());
    write_attribute(d.get(), "count", H5T_STD_I64LE, H5T_NATIVE_INT64, &count, 1, true, sw);
    for (std::size_t k = 0; k < b.names.size(); ++k)
      write_string_attribute(d.get(), fmt::format("name_{}", k), b.names[k], sw);
  }
  write_attribute(file.get(), "global_rotation_y_deg", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                  &b.global_rotation_y_deg, 1, true, root);
  file.close(root, "H5Fclose");
  // The XDMF file appears once the data it points to is whole.
  write_text_file((std::filesystem::path(dir) / "boundary.xdmf").string(), boundary_xdmf(n, b.names));
}

}  // namespace sph::io
