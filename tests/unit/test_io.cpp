// The I/O layer: series.h5, particles.h5 + particles.xdmf, summary.toml, atomic text files.
// Everything written is read back with the HDF5 C API (or toml++) and compared exactly.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include "io/output.hpp"

namespace fs = std::filesystem;
using sph::io::ParticleFields;
using sph::io::SeriesWriter;
using sph::io::SnapshotWriter;
using sph::io::SummaryEntry;

namespace {

// A fresh directory under /tmp per test, removed afterwards (set SPH_IO_KEEP=1 to keep it).
class IoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           (std::string("sph_io_") + info->test_suite_name() + "_" + info->name() + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (std::getenv("SPH_IO_KEEP") == nullptr) fs::remove_all(dir_);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};
class IoSeries : public IoTest {};
class IoSnapshot : public IoTest {};
class IoSummary : public IoTest {};
class IoTextFile : public IoTest {};

// RAII for the test's own HDF5 handles.
struct H5 {
  hid_t id;
  herr_t (*close)(hid_t);
  H5(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  H5(const H5&) = delete;
  H5& operator=(const H5&) = delete;
  ~H5() {
    if (id >= 0) close(id);
  }
};

struct Dataset {
  std::vector<hsize_t> dims;
  std::vector<hsize_t> maxdims;
  bool chunked = false;
  std::vector<double> values;
};

// Reads a whole dataset of doubles; fails the test (empty result) if it does not exist.
Dataset read_dataset(const std::string& file, const std::string& name) {
  Dataset out;
  H5 f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  EXPECT_GE(f.id, 0) << file;
  if (f.id < 0) return out;
  H5 d(H5Dopen2(f.id, name.c_str(), H5P_DEFAULT), H5Dclose);
  EXPECT_GE(d.id, 0) << file << ":" << name;
  if (d.id < 0) return out;
  H5 space(H5Dget_space(d.id), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.id);
  out.dims.resize(rank);
  out.maxdims.resize(rank);
  H5Sget_simple_extent_dims(space.id, out.dims.data(), out.maxdims.data());
  H5 dcpl(H5Dget_create_plist(d.id), H5Pclose);
  out.chunked = H5Pget_layout(dcpl.id) == H5D_CHUNKED;
  H5 type(H5Dget_type(d.id), H5Tclose);
  EXPECT_EQ(H5Tget_class(type.id), H5T_FLOAT);
  EXPECT_EQ(H5Tget_size(type.id), 8u);
  out.values.resize(H5Sget_simple_extent_npoints(space.id));
  if (!out.values.empty()) {
    EXPECT_GE(H5Dread(d.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.values.data()),
              0);
  }
  return out;
}

// Reads a double (or integer, converted) attribute of an object.
std::vector<double> read_attribute(const std::string& file, const std::string& object,
                                   const std::string& name) {
  H5 f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  H5 o(H5Oopen(f.id, object.c_str(), H5P_DEFAULT), H5Oclose);
  EXPECT_GE(o.id, 0) << object;
  H5 a(H5Aopen(o.id, name.c_str(), H5P_DEFAULT), H5Aclose);
  EXPECT_GE(a.id, 0) << object << " @" << name;
  if (a.id < 0) return {};
  H5 space(H5Aget_space(a.id), H5Sclose);
  std::vector<double> v(H5Sget_simple_extent_npoints(space.id));
  if (!v.empty()) H5Aread(a.id, H5T_NATIVE_DOUBLE, v.data());
  return v;
}

std::int64_t read_int_attribute(const std::string& file, const std::string& object,
                                const std::string& name) {
  H5 f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  H5 o(H5Oopen(f.id, object.c_str(), H5P_DEFAULT), H5Oclose);
  H5 a(H5Aopen(o.id, name.c_str(), H5P_DEFAULT), H5Aclose);
  H5 type(H5Aget_type(a.id), H5Tclose);
  EXPECT_EQ(H5Tget_class(type.id), H5T_INTEGER);
  std::int64_t v = -1;
  EXPECT_GE(H5Aread(a.id, H5T_NATIVE_INT64, &v), 0);
  return v;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto pos = text.find(what); pos != std::string::npos; pos = text.find(what, pos + 1)) ++n;
  return n;
}

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "<no exception>";
}

// ---------------------------------------------------------------------------------------------
// series.h5

TEST_F(IoSeries, NestedOneDimensionalDatasets) {
  const std::string file = path("series.h5");
  constexpr int samples = 600;  // more than two chunks of 256
  {
    SeriesWriter w(file);
    for (int i = 0; i < samples; ++i) {
      w.append("time", 0.01 * i);
      w.append("kinetic_energy", 1.0 / (i + 1));
      w.append("gauges/g1/depth", std::sqrt(static_cast<double>(i)));
      w.append("/gauges/g2/depth", -i * 1e-300);  // leading '/' names the same tree
      if (i % 2 == 0) w.append("gauges/g1/front_velocity", i + 0.5);
    }
  }
  const Dataset time = read_dataset(file, "/time");
  ASSERT_EQ(time.dims, std::vector<hsize_t>{samples});
  EXPECT_EQ(time.maxdims, std::vector<hsize_t>{H5S_UNLIMITED});
  EXPECT_TRUE(time.chunked);
  const Dataset ke = read_dataset(file, "kinetic_energy");
  const Dataset d1 = read_dataset(file, "gauges/g1/depth");
  const Dataset d2 = read_dataset(file, "gauges/g2/depth");
  const Dataset v1 = read_dataset(file, "gauges/g1/front_velocity");
  ASSERT_EQ(ke.values.size(), samples);
  ASSERT_EQ(d1.values.size(), samples);
  ASSERT_EQ(d2.values.size(), samples);
  ASSERT_EQ(v1.values.size(), samples / 2);
  for (int i = 0; i < samples; ++i) {
    EXPECT_EQ(time.values[i], 0.01 * i) << i;
    EXPECT_EQ(ke.values[i], 1.0 / (i + 1)) << i;
    EXPECT_EQ(d1.values[i], std::sqrt(static_cast<double>(i))) << i;
    EXPECT_EQ(d2.values[i], -i * 1e-300) << i;
  }
  for (int i = 0; i < samples / 2; ++i) EXPECT_EQ(v1.values[i], 2 * i + 0.5) << i;
}

TEST_F(IoSeries, TwoDimensionalRows) {
  const std::string file = path("series.h5");
  {
    SeriesWriter w(file);
    for (int r = 0; r < 300; ++r) {
      const std::array<double, 4> row{r * 1.0, r + 0.25, -r * 3.0, 1e10 * r};
      w.append_row("structures/b1/pressure", row);
      w.append("time", r * 0.5);
    }
  }
  const Dataset p = read_dataset(file, "structures/b1/pressure");
  ASSERT_EQ(p.dims, (std::vector<hsize_t>{300, 4}));
  EXPECT_EQ(p.maxdims, (std::vector<hsize_t>{H5S_UNLIMITED, 4}));
  EXPECT_TRUE(p.chunked);
  for (int r = 0; r < 300; ++r) {
    EXPECT_EQ(p.values[4 * r + 0], r * 1.0);
    EXPECT_EQ(p.values[4 * r + 1], r + 0.25);
    EXPECT_EQ(p.values[4 * r + 2], -r * 3.0);
    EXPECT_EQ(p.values[4 * r + 3], 1e10 * r);
  }
  EXPECT_EQ(read_dataset(file, "time").dims, std::vector<hsize_t>{300});
}

TEST_F(IoSeries, RowOfOtherLengthIsRejected) {
  const std::string file = path("series.h5");
  {
    SeriesWriter w(file);
    const std::vector<double> three{1, 2, 3};
    const std::vector<double> two{4, 5};
    w.append_row("structures/b1/pressure", three);
    EXPECT_THROW(w.append_row("structures/b1/pressure", two), std::invalid_argument);
    const std::string msg = error_of([&] { w.append_row("structures/b1/pressure", two); });
    EXPECT_NE(msg.find("structures/b1/pressure"), std::string::npos) << msg;
    EXPECT_NE(msg.find(file), std::string::npos) << msg;
    EXPECT_THROW(w.append("structures/b1/pressure", 1.0), std::invalid_argument);
    EXPECT_THROW(w.append_row("structures/b1/pressure", std::vector<double>{}),
                 std::invalid_argument);
    w.append("time", 1.0);
    EXPECT_THROW(w.append_row("time", three), std::invalid_argument);
    w.append_row("structures/b1/pressure", three);  // still usable
  }
  const Dataset p = read_dataset(file, "structures/b1/pressure");
  ASSERT_EQ(p.dims, (std::vector<hsize_t>{2, 3}));
  EXPECT_EQ(p.values, (std::vector<double>{1, 2, 3, 1, 2, 3}));
  EXPECT_EQ(read_dataset(file, "time").values, std::vector<double>{1.0});
}

TEST_F(IoSeries, AttributesOnDatasetsAndGroupsAreReplaced) {
  const std::string file = path("series.h5");
  std::vector<double> big(20000);  // 160 kB: beyond the 64 kB compact attribute limit
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = 0.5 * static_cast<double>(i);
  {
    SeriesWriter w(file);
    w.append_row("structures/b1/pressure", std::vector<double>{1, 2});
    const std::vector<double> coords{0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
    w.set_attribute("structures/b1/pressure", "points", coords);
    w.set_attribute("structures/b1", "origin", std::vector<double>{1.0, 2.0, 3.0});
    w.set_attribute("structures/b1", "origin", std::vector<double>{-7.0});  // replaced
    w.set_attribute("/", "version", std::vector<double>{2.0});
    w.set_attribute("structures", "lattice", big);
    w.set_attribute("structures", "empty", std::vector<double>{});
  }
  EXPECT_EQ(read_attribute(file, "structures/b1/pressure", "points"),
            (std::vector<double>{0.1, 0.2, 0.3, 0.4, 0.5, 0.6}));
  EXPECT_EQ(read_attribute(file, "structures/b1", "origin"), std::vector<double>{-7.0});
  EXPECT_EQ(read_attribute(file, "/", "version"), std::vector<double>{2.0});
  EXPECT_EQ(read_attribute(file, "structures", "lattice"), big);
  EXPECT_TRUE(read_attribute(file, "structures", "empty").empty());
}

TEST_F(IoSeries, ErrorsNameFileAndObject) {
  const std::string file = path("series.h5");
  SeriesWriter w(file);
  w.append("time", 0.0);
  // "time" is a dataset, so it cannot hold "time/x".
  const std::string msg = error_of([&] { w.append("time/x", 1.0); });
  EXPECT_NE(msg.find(file), std::string::npos) << msg;
  EXPECT_NE(msg.find("time/x"), std::string::npos) << msg;
  EXPECT_NE(msg.find("H5Dcreate2"), std::string::npos) << msg;
  EXPECT_THROW(w.append("time/x", 1.0), std::runtime_error);

  const std::string attr = error_of([&] { w.set_attribute("gauges/none", "a", {}); });
  EXPECT_NE(attr.find(file), std::string::npos) << attr;
  EXPECT_NE(attr.find("gauges/none"), std::string::npos) << attr;
  w.append("time", 1.0);  // the writer survives a failed call
}

TEST_F(IoSeries, FlushPutsDataOnDisk) {
  const std::string file = path("series.h5");
  const std::string copy = path("copy.h5");
  SeriesWriter w(file);
  for (int i = 0; i < 10; ++i) w.append("gauges/g1/depth", i * 0.1);
  w.flush();
  fs::copy_file(file, copy);  // what a reader sees while the run goes on
  const Dataset d = read_dataset(copy, "gauges/g1/depth");
  ASSERT_EQ(d.dims, std::vector<hsize_t>{10});
  for (int i = 0; i < 10; ++i) EXPECT_EQ(d.values[i], i * 0.1);
}

TEST_F(IoSeries, UnwritablePathThrows) {
  std::ofstream(path("file")) << "x";
  const std::string bad = path("file") + "/series.h5";  // below a regular file
  EXPECT_THROW(SeriesWriter{bad}, std::runtime_error);
  const std::string msg = error_of([&] { SeriesWriter w(bad); });
  EXPECT_NE(msg.find(bad), std::string::npos) << msg;
}

// ---------------------------------------------------------------------------------------------
// particles.h5 + particles.xdmf

struct Particles {
  std::vector<double> position, velocity, density, pressure, strain_rate;
  std::vector<std::int64_t> id;
  explicit Particles(std::size_t n, double seed) {
    for (std::size_t i = 0; i < n; ++i) {
      const double x = seed + static_cast<double>(i);
      position.insert(position.end(), {x, 2 * x, -x / 3});
      velocity.insert(velocity.end(), {x / 7, 0.0, -1.0 - x});
      density.push_back(1500 + x);
      pressure.push_back(x * x / 11);
      strain_rate.push_back(1.0 / (1.0 + x));
      id.push_back(static_cast<std::int64_t>(3 * i + 1));
    }
  }
  ParticleFields fields() const { return {position, velocity, density, pressure, strain_rate, id}; }
};

// Checks that tags nest properly (a small well-formedness check, no XML library needed).
::testing::AssertionResult well_formed(const std::string& xml) {
  std::vector<std::string> open;
  const std::regex tag(R"(<(/?)([A-Za-z_:][\w:.-]*)[^>]*?(/?)>)");
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), tag); it != std::sregex_iterator();
       ++it) {
    const auto& m = *it;
    if (m[1] == "/") {
      if (open.empty() || open.back() != m[2])
        return ::testing::AssertionFailure() << "unbalanced </" << m[2] << ">";
      open.pop_back();
    } else if (m[3] != "/") {
      open.push_back(m[2]);
    }
  }
  if (!open.empty()) return ::testing::AssertionFailure() << "unclosed <" << open.back() << ">";
  return ::testing::AssertionSuccess();
}

// Every DataItem "particles.h5:/path" in the XDMF file: its Dimensions, NumberType, file, path.
struct Reference {
  std::string dims, type, file, object;
};
std::vector<Reference> references(const std::string& xml) {
  std::vector<Reference> out;
  const std::regex item(R"re(<DataItem Dimensions="([0-9 ]+)" NumberType="(Float|Int)" )re"
                        R"re(Precision="8" Format="HDF">([^:<]+):([^<]+)</DataItem>)re");
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), item); it != std::sregex_iterator();
       ++it)
    out.push_back({(*it)[1], (*it)[2], (*it)[3], (*it)[4]});
  return out;
}

// The particle count of each Polyvertex topology that takes a slab of /connectivity.
std::vector<std::size_t> connectivity_slabs(const std::string& xml) {
  std::vector<std::size_t> out;
  const std::regex slab(R"re(<DataItem ItemType="HyperSlab" Dimensions="(\d+)" Type="HyperSlab">)re"
                        R"re(\s*<DataItem Dimensions="3 1" Format="XML">0 1 (\d+)</DataItem>)re");
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), slab); it != std::sregex_iterator();
       ++it) {
    EXPECT_EQ((*it)[1], (*it)[2]);
    out.push_back(std::stoul((*it)[1]));
  }
  return out;
}

std::vector<std::int64_t> read_int64_dataset(const std::string& file, const std::string& name) {
  H5 f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  H5 d(H5Dopen2(f.id, name.c_str(), H5P_DEFAULT), H5Dclose);
  EXPECT_GE(d.id, 0) << name;
  if (d.id < 0) return {};
  H5 space(H5Dget_space(d.id), H5Sclose);
  std::vector<std::int64_t> v(H5Sget_simple_extent_npoints(space.id));
  if (!v.empty()) H5Dread(d.id, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  return v;
}

std::vector<std::int64_t> iota(std::int64_t n) {
  std::vector<std::int64_t> v(n);
  for (std::int64_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

std::string dims_text(const std::vector<hsize_t>& dims) {
  std::string s;
  for (hsize_t d : dims) s += (s.empty() ? "" : " ") + std::to_string(d);
  return s;
}

TEST_F(IoSnapshot, DatasetsAndAttributes) {
  const Particles a(5, 0.0), b(5, 10.0);
  {
    SnapshotWriter w(dir_.string());
    w.write(0.0, 0, a.fields());
    w.write(0.125, 123, b.fields());
  }
  const std::string h5 = path("particles.h5");
  const Dataset pos = read_dataset(h5, "/step_000000123/position");
  ASSERT_EQ(pos.dims, (std::vector<hsize_t>{5, 3}));
  EXPECT_EQ(pos.values, b.position);
  const Dataset vel = read_dataset(h5, "/step_000000123/velocity");
  ASSERT_EQ(vel.dims, (std::vector<hsize_t>{5, 3}));
  EXPECT_EQ(vel.values, b.velocity);
  for (const auto& [name, expected] :
       {std::pair{"density", b.density}, std::pair{"pressure", b.pressure},
        std::pair{"strain_rate", b.strain_rate}}) {
    const Dataset d = read_dataset(h5, std::string("/step_000000123/") + name);
    EXPECT_EQ(d.dims, std::vector<hsize_t>{5}) << name;
    EXPECT_EQ(d.values, expected) << name;
  }
  // speed = |velocity|, to the last bit of the square root of the sum of squares.
  const Dataset speed = read_dataset(h5, "/step_000000123/speed");
  ASSERT_EQ(speed.dims, std::vector<hsize_t>{5});
  for (std::size_t i = 0; i < 5; ++i) {
    const double* v = &b.velocity[3 * i];
    EXPECT_EQ(speed.values[i], std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])) << i;
  }
  EXPECT_DOUBLE_EQ(speed.values[2], std::hypot(12.0 / 7, 13.0));  // x = 12: v = (12/7, 0, -13)
  EXPECT_EQ(read_int64_dataset(h5, "/step_000000123/id"), b.id);
  EXPECT_EQ(read_dataset(h5, "/step_000000000/position").values, a.position);
  EXPECT_EQ(read_attribute(h5, "/step_000000123", "time"), std::vector<double>{0.125});
  EXPECT_EQ(read_int_attribute(h5, "/step_000000123", "step"), 123);
  EXPECT_EQ(read_int_attribute(h5, "/step_000000000", "step"), 0);
}

TEST_F(IoSnapshot, XdmfIsATemporalCollectionOfPolyvertexGrids) {
  const Particles a(4, 0.0), b(7, 1.0), c(2, 2.0);
  SnapshotWriter w(dir_.string());
  w.write(0.0, 0, a.fields());
  w.write(0.1, 50, b.fields());
  w.write(0.2025, 100, c.fields());  // the XDMF file is valid after every snapshot

  const std::string xml = read_text(path("particles.xdmf"));
  EXPECT_FALSE(fs::exists(path("particles.xdmf.tmp")));
  EXPECT_TRUE(well_formed(xml)) << xml;
  EXPECT_NE(xml.find("<Xdmf Version=\"3.0\""), std::string::npos);
  EXPECT_EQ(count(xml, "<Grid "), 4u) << xml;  // the collection and one grid per snapshot
  EXPECT_EQ(count(xml, "GridType=\"Collection\" CollectionType=\"Temporal\""), 1u);
  EXPECT_EQ(count(xml, "GridType=\"Uniform\""), 3u);
  EXPECT_NE(xml.find("<Time Value=\"0\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<Time Value=\"0.1\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<Time Value=\"0.2025\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"7\""),
            std::string::npos);
  EXPECT_EQ(count(xml, "<Geometry GeometryType=\"XYZ\">"), 3u);
  EXPECT_EQ(count(xml, "<Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">"),
            3u);
  for (const char* s : {"density", "pressure", "strain_rate", "speed", "id"}) {
    EXPECT_EQ(count(xml, std::string("<Attribute Name=\"") + s +
                             "\" AttributeType=\"Scalar\" Center=\"Node\">"),
              3u)
        << s;
  }
  EXPECT_EQ(count(xml, "Dimensions=\"7 3\""), 2u);  // geometry and velocity of step 50
  EXPECT_EQ(count(xml, "Dimensions=\"7\" NumberType=\"Float\""), 4u);  // its scalars
  EXPECT_EQ(count(xml, "Dimensions=\"7\" NumberType=\"Int\" Precision=\"8\" Format=\"HDF\">particles.h5:/step_000000050/id"), 1u);

  // Each topology takes the first n entries of /connectivity = 0..6 (7: the largest n).
  EXPECT_EQ(connectivity_slabs(xml), (std::vector<std::size_t>{4, 7, 2}));
  EXPECT_EQ(read_int64_dataset(path("particles.h5"), "/connectivity"), iota(7));

  // Every reference is relative and names a dataset of exactly the stated shape.
  const auto refs = references(xml);
  ASSERT_EQ(refs.size(), 24u) << xml;  // 7 fields and the connectivity, per snapshot
  EXPECT_EQ(std::count_if(refs.begin(), refs.end(),
                          [](const Reference& r) {
                            return r.type == "Int" && r.object == "/connectivity" && r.dims == "7";
                          }),
            3);
  H5 f(H5Fopen(path("particles.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  ASSERT_GE(f.id, 0);
  for (const Reference& r : refs) {
    EXPECT_EQ(r.file, "particles.h5");
    EXPECT_TRUE(r.object.rfind("/step_", 0) == 0 || r.object == "/connectivity") << r.object;
    H5 d(H5Dopen2(f.id, r.object.c_str(), H5P_DEFAULT), H5Dclose);
    ASSERT_GE(d.id, 0) << r.object;
    H5 space(H5Dget_space(d.id), H5Sclose);
    std::vector<hsize_t> dims(H5Sget_simple_extent_ndims(space.id));
    H5Sget_simple_extent_dims(space.id, dims.data(), nullptr);
    EXPECT_EQ(dims_text(dims), r.dims) << r.object;
  }
}

TEST_F(IoSnapshot, WithNoParticlesIsValid) {
  {
    SnapshotWriter w(dir_.string());
    const Particles none(0, 0.0);
    w.write(1.5, 7, none.fields());
  }
  const Dataset pos = read_dataset(path("particles.h5"), "/step_000000007/position");
  EXPECT_EQ(pos.dims, (std::vector<hsize_t>{0, 3}));
  EXPECT_EQ(read_dataset(path("particles.h5"), "/step_000000007/density").dims,
            std::vector<hsize_t>{0});
  const std::string xml = read_text(path("particles.xdmf"));
  EXPECT_TRUE(well_formed(xml)) << xml;
  EXPECT_NE(xml.find("NumberOfElements=\"0\""), std::string::npos);
  EXPECT_EQ(count(xml, "Dimensions=\"0 3\""), 2u);
  EXPECT_EQ(references(xml).size(), 7u);  // no connectivity slab for an empty topology
  EXPECT_TRUE(connectivity_slabs(xml).empty());
  EXPECT_TRUE(read_int64_dataset(path("particles.h5"), "/connectivity").empty());
}

TEST_F(IoSnapshot, EmptyAndFullSnapshotsMix) {
  {
    SnapshotWriter w(dir_.string());
    w.write(0.0, 0, Particles(4, 0.0).fields());
    w.write(0.5, 10, Particles(0, 0.0).fields());
    w.write(1.0, 20, Particles(2, 0.0).fields());
  }
  const std::string xml = read_text(path("particles.xdmf"));
  EXPECT_TRUE(well_formed(xml)) << xml;
  EXPECT_EQ(count(xml, "<Grid "), 4u);
  EXPECT_EQ(connectivity_slabs(xml), (std::vector<std::size_t>{4, 2}));
  EXPECT_EQ(read_int64_dataset(path("particles.h5"), "/connectivity"), iota(4));
  EXPECT_EQ(read_dataset(path("particles.h5"), "/step_000000020/position").values,
            Particles(2, 0.0).position);
}

TEST_F(IoSnapshot, XdmfAppearsWithTheFirstSnapshot) {
  // A particles.xdmf from an earlier run would point into the truncated particles.h5.
  std::ofstream(path("particles.xdmf")) << "<Xdmf>stale</Xdmf>";
  SnapshotWriter w(dir_.string());
  EXPECT_FALSE(fs::exists(path("particles.xdmf")));
  w.write(0.0, 0, Particles(1, 0.0).fields());
  const std::string xml = read_text(path("particles.xdmf"));
  EXPECT_TRUE(well_formed(xml)) << xml;
  EXPECT_EQ(count(xml, "<Grid "), 2u);
}

TEST_F(IoSnapshot, BadInputIsRejected) {
  SnapshotWriter w(dir_.string());
  Particles p(3, 0.0);
  p.density.pop_back();
  EXPECT_THROW(w.write(0.0, 1, p.fields()), std::invalid_argument);
  Particles q(3, 0.0);
  q.position.pop_back();
  EXPECT_THROW(w.write(0.0, 1, q.fields()), std::invalid_argument);
  const Particles ok(3, 0.0);
  EXPECT_THROW(w.write(std::nan(""), 1, ok.fields()), std::invalid_argument);
  EXPECT_THROW(w.write(0.0, -1, ok.fields()), std::invalid_argument);
  w.write(0.0, 1, ok.fields());
  EXPECT_THROW(w.write(0.1, 1, ok.fields()), std::invalid_argument);  // same step twice
  EXPECT_EQ(count(read_text(path("particles.xdmf")), "<Grid "), 2u);
}

TEST_F(IoSnapshot, UnwritableDirThrows) {
  std::ofstream(path("file")) << "x";
  const std::string bad = path("file") + "/run";
  const std::string msg = error_of([&] { SnapshotWriter w(bad); });
  EXPECT_NE(msg.find(bad), std::string::npos) << msg;
  EXPECT_THROW(SnapshotWriter{bad}, std::runtime_error);
}

// ---------------------------------------------------------------------------------------------
// boundary.h5 + boundary.xdmf

std::string read_string_attribute(const std::string& file, const std::string& object, const std::string& name) {
  H5 f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  H5 o(H5Oopen(f.id, object.c_str(), H5P_DEFAULT), H5Oclose);
  H5 a(H5Aopen(o.id, name.c_str(), H5P_DEFAULT), H5Aclose);
  EXPECT_GE(a.id, 0) << object << " @" << name;
  if (a.id < 0) return {};
  H5 type(H5Aget_type(a.id), H5Tclose);
  std::string out(H5Tget_size(type.id), '\0');
  H5Aread(a.id, type.id, out.data());
  while (!out.empty() && out.back() == '\0') out.pop_back();
  return out;
}

TEST_F(IoSnapshot, BoundaryHoldsPositionsStructuresAndTheirNames) {
  sph::io::BoundaryParticles b;
  b.position = {0.0, 0.1, -0.005, 0.5, 0.1, 0.01, 0.51, 0.2, 0.02};
  b.structure = {0, 2, 2};
  b.names = {"floor", "walls", "row1.b1+row1.b3"};
  b.global_rotation_y_deg = 26.0;
  sph::io::write_boundary(dir_.string(), b);
  const std::string h5 = path("boundary.h5");
  const Dataset pos = read_dataset(h5, "/position");
  EXPECT_EQ(pos.dims, (std::vector<hsize_t>{3, 3}));
  EXPECT_EQ(pos.values, b.position);
  EXPECT_EQ(read_int64_dataset(h5, "/structure"), (std::vector<std::int64_t>{0, 2, 2}));
  EXPECT_EQ(read_int64_dataset(h5, "/connectivity"), iota(3));
  EXPECT_EQ(read_int_attribute(h5, "/structure", "count"), 3);
  for (std::size_t k = 0; k < 3; ++k)
    EXPECT_EQ(read_string_attribute(h5, "/structure", "name_" + std::to_string(k)), b.names[k]) << k;
  EXPECT_EQ(read_attribute(h5, "/", "global_rotation_y_deg"), std::vector<double>{26.0});
  const std::string xml = read_text(path("boundary.xdmf"));
  EXPECT_TRUE(well_formed(xml)) << xml;
  EXPECT_NE(xml.find("<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"3\""), std::string::npos);
  EXPECT_NE(xml.find("<Attribute Name=\"structure\" AttributeType=\"Scalar\" Center=\"Node\">"),
            std::string::npos);
  EXPECT_NE(xml.find("boundary.h5:/position"), std::string::npos);
  EXPECT_NE(xml.find("2 row1.b1+row1.b3"), std::string::npos);  // the mapping, for a reader of the file
}

TEST_F(IoSnapshot, BoundaryRejectsAnIndexWithoutAName) {
  sph::io::BoundaryParticles b;
  b.position = {0.0, 0.0, 0.0};
  b.structure = {2};
  b.names = {"floor", "walls"};
  EXPECT_THROW(sph::io::write_boundary(dir_.string(), b), std::invalid_argument);
  b.structure = {0, 0};
  EXPECT_THROW(sph::io::write_boundary(dir_.string(), b), std::invalid_argument);  // 2 indices, 1 position
}

TEST_F(IoSnapshot, ViewScriptHoldsTheRunsNumbers) {
  sph::io::ViewSettings v;
  v.scene = "flume-baffles-quick";
  v.model = "strip";
  v.strips = 3;
  v.strip_width = 0.2 / 3;
  v.rotation_y_deg = 26.0;
  v.names = {"floor", "walls", "row1.b1+row1.b2+row1.b3"};
  sph::io::write_view_script(dir_.string(), v);
  const std::string py = read_text(path("view.py"));
  for (const char* line : {"SCENE = \"flume-baffles-quick\"", "MODEL = \"strip\"", "STRIPS = 3",
                           "STRIP_WIDTH = 0.06666666666666667", "ROTATION_Y_DEG = 26",
                           "STRUCTURES = [\"floor\", \"walls\", \"row1.b1+row1.b2+row1.b3\"]",
                           "t.Transform.Rotate = [0.0, ROTATION_Y_DEG, 0.0]", "Reflect(Input="})
    EXPECT_NE(py.find(line), std::string::npos) << line;
}

// ---------------------------------------------------------------------------------------------
// summary.toml and text files

TEST_F(IoSummary, ExactText) {
  const std::string file = path("summary.toml");
  sph::io::write_summary(file, {
                                   {"particles", std::int64_t{1200}},
                                   {"ranks", 4},
                                   {"sim_time_s", 2.5},
                                   {"end_reason", "completed"},
                                   {"stop_at_rest", true},
                                   {"converged", false},
                                   {"gauge.g1.max_depth_m", 0.081},
                                   {"gauge.g1.froude", 0.1 + 0.2},
                                   {"runout_m", 0.0},
                                   {"mass_initial_kg", 100.0},
                                   {"energy.potential_initial_j", -1.5e-7},
                                   {"energy.kinetic_peak_j", 1e300},
                                   {"model.kind", "str\"ip\\\n\t\x01"},
                               });
  EXPECT_EQ(read_text(file),
            "particles = 1200\n"
            "ranks = 4\n"
            "sim_time_s = 2.5\n"
            "end_reason = \"completed\"\n"
            "stop_at_rest = true\n"
            "converged = false\n"
            "gauge.g1.max_depth_m = 0.081\n"
            "gauge.g1.froude = 0.30000000000000004\n"
            "runout_m = 0.0\n"
            "mass_initial_kg = 100.0\n"
            "energy.potential_initial_j = -1.5e-07\n"
            "energy.kinetic_peak_j = 1e+300\n"
            "model.kind = \"str\\\"ip\\\\\\n\\t\\u0001\"\n");
  EXPECT_FALSE(fs::exists(file + ".tmp"));
}

TEST_F(IoSummary, ReadsBackAsTomlWithTypesAndValues) {
  const std::string file = path("summary.toml");
  const double third = 1.0 / 3.0;
  const double tiny = std::numeric_limits<double>::denorm_min();
  const double huge = std::numeric_limits<double>::max();
  sph::io::write_summary(file, {{"steps", std::int64_t{-9007199254740993}},
                                {"a.third", third},
                                {"a.tiny", tiny},
                                {"a.huge", -huge},
                                {"a.whole", 3.0},
                                {"a.neg_zero", -0.0},
                                {"b.name", "gate \"A\" ü"}});
  const toml::table t = toml::parse_file(file);
  EXPECT_EQ(t["steps"].value<std::int64_t>(), -9007199254740993);
  ASSERT_TRUE(t["a"]["third"].is_floating_point());
  EXPECT_EQ(t["a"]["third"].value<double>(), third);
  EXPECT_EQ(t["a"]["tiny"].value<double>(), tiny);
  EXPECT_EQ(t["a"]["huge"].value<double>(), -huge);
  ASSERT_TRUE(t["a"]["whole"].is_floating_point());
  EXPECT_EQ(t["a"]["whole"].value<double>(), 3.0);
  EXPECT_TRUE(std::signbit(*t["a"]["neg_zero"].value<double>()));
  EXPECT_EQ(t["b"]["name"].value<std::string>(), "gate \"A\" ü");
}

TEST_F(IoSummary, RejectsNonFiniteNumbers) {
  const std::string file = path("summary.toml");
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(),
                           std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity()}) {
    const std::vector<SummaryEntry> entries{{"particles", std::int64_t{10}},
                                            {"gauge.g1.max_depth_m", bad}};
    EXPECT_THROW(sph::io::write_summary(file, entries), std::invalid_argument);
    const std::string msg = error_of([&] { sph::io::write_summary(file, entries); });
    EXPECT_NE(msg.find("gauge.g1.max_depth_m"), std::string::npos) << msg;
  }
  EXPECT_FALSE(fs::exists(file));  // nothing written, not even the good entries
  EXPECT_FALSE(fs::exists(file + ".tmp"));
}

TEST_F(IoSummary, RejectsDuplicateAndConflictingKeys) {
  const std::string file = path("summary.toml");
  const std::string dup = error_of([&] {
    sph::io::write_summary(file, {{"runout_m", 1.0}, {"steps", 3}, {"runout_m", 2.0}});
  });
  EXPECT_NE(dup.find("duplicate key 'runout_m'"), std::string::npos) << dup;
  EXPECT_THROW(sph::io::write_summary(file, {{"a", 1.0}, {"a", 1.0}}), std::invalid_argument);
  // gauge.g1 cannot be both a value and the table holding gauge.g1.froude.
  EXPECT_THROW(sph::io::write_summary(file, {{"gauge.g1.froude", 1.0}, {"gauge.g1", 2.0}}),
               std::invalid_argument);
  for (const char* key : {"", "a..b", ".a", "a.", "a b", "gauge.g 1", "x=y"}) {
    EXPECT_THROW(sph::io::write_summary(file, {{key, 1.0}}), std::invalid_argument) << key;
  }
  EXPECT_FALSE(fs::exists(file));
}

TEST_F(IoTextFile, ReplacesAtomically) {
  const std::string file = path("resolved.toml");
  sph::io::write_text_file(file, "old = 1\n");
  sph::io::write_text_file(file, "new = 2\n");
  EXPECT_EQ(read_text(file), "new = 2\n");
  EXPECT_FALSE(fs::exists(file + ".tmp"));
  sph::io::write_text_file(file, "");
  EXPECT_EQ(read_text(file), "");
}

TEST_F(IoTextFile, UnwritablePathThrows) {
  std::ofstream(path("file")) << "x";
  const std::string bad = path("file") + "/summary.toml";
  const std::string msg = error_of([&] { sph::io::write_text_file(bad, "x = 1\n"); });
  EXPECT_NE(msg.find(bad), std::string::npos) << msg;
  EXPECT_THROW(sph::io::write_text_file(bad, "x"), std::runtime_error);
  EXPECT_THROW(sph::io::write_summary(bad, {{"x", 1.0}}), std::runtime_error);
  // A directory in the way of the rename.
  fs::create_directories(path("taken/sub"));
  EXPECT_THROW(sph::io::write_text_file(path("taken"), "x"), std::runtime_error);
  EXPECT_FALSE(fs::exists(path("taken.tmp")));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// checkpoint.h5 and the restart side of the writers.

namespace {
class IoCheckpoint : public IoTest {};

// A series file with 1-D, nested and 2-D datasets and attributes on a dataset, a group and /.
sph::io::SeriesData some_series(const std::string& file) {
  SeriesWriter w(file);
  for (int k = 0; k < 3; ++k) {
    w.append("time", 0.1 * k);
    w.append("gauges/g1/depth", 1.0 / (k + 1));
    w.append_row("structures/b1/pressure", std::vector<double>{double(k), 2.0 * k});
  }
  w.set_attribute("structures/b1/pressure", "points_xyz_m", std::vector<double>{0.1, 0.2, 0.3, 0.4, 0.5, 0.6});
  w.set_attribute("structures/b1", "origin", std::vector<double>{-7.0});
  w.set_attribute("/", "version", std::vector<double>{2.0});
  return w.data();
}
}  // namespace

TEST_F(IoCheckpoint, SeriesWriterKeepsWhatItWroteAndStartsANewFileWithIt) {
  const sph::io::SeriesData d = some_series(path("a.h5"));
  ASSERT_EQ(d.datasets.size(), 3u);
  EXPECT_EQ(d.datasets.at("gauges/g1/depth").values, (std::vector<double>{1.0, 0.5, 1.0 / 3}));
  EXPECT_EQ(d.datasets.at("structures/b1/pressure").cols, 2u);
  EXPECT_EQ(d.attributes.at("").at("version"), std::vector<double>{2.0});
  {
    SeriesWriter w(path("b.h5"), d);
    EXPECT_EQ(w.data(), d);
    w.append("time", 0.3);
    w.append_row("structures/b1/pressure", std::vector<double>{3.0, 6.0});
  }
  EXPECT_EQ(read_dataset(path("b.h5"), "time").values, (std::vector<double>{0.0, 0.1, 0.2, 0.3}));
  const Dataset p = read_dataset(path("b.h5"), "structures/b1/pressure");
  EXPECT_EQ(p.dims, (std::vector<hsize_t>{4, 2}));
  EXPECT_EQ(p.values, (std::vector<double>{0, 0, 1, 2, 2, 4, 3, 6}));
  EXPECT_EQ(read_attribute(path("b.h5"), "structures/b1/pressure", "points_xyz_m").size(), 6u);
  EXPECT_EQ(read_attribute(path("b.h5"), "/", "version"), std::vector<double>{2.0});
}

TEST_F(IoCheckpoint, RoundTrip) {
  sph::io::Checkpoint c;
  c.scene = "[run]\nend_time = 1.0  # s, \"quoted\"\n";
  c.scene_name = "collapse";
  c.id = {4, 0, 7};
  c.fields = {{"x_n", 3, {1, 2, 3, 4, 5, 6, 7, 8, 9.5}}, {"rho_n", 1, {1680, 1681, -0.0}}};
  c.state = {{"solver.step", {100}}, {"solver.v_max", {0.25}}, {"loads.pressure_sum_pa", {0, 1e-5, 75}},
             {"rest.since_s", {}}};
  c.series = some_series(path("series.h5"));
  const std::string tmp = path("checkpoint.h5.tmp"), file = path("checkpoint.h5");
  sph::io::write_checkpoint_rows(tmp, c, 0, 3);
  sph::io::write_checkpoint_state(tmp, c);
  sph::io::replace_file(tmp, file);
  EXPECT_FALSE(fs::exists(tmp));
  const sph::io::Checkpoint r = sph::io::read_checkpoint(file);
  EXPECT_EQ(r.scene, c.scene);
  EXPECT_EQ(r.scene_name, c.scene_name);
  EXPECT_EQ(r.id, c.id);
  EXPECT_EQ(r.field("x_n").cols, 3u);
  EXPECT_EQ(r.field("x_n").values, c.field("x_n").values);
  EXPECT_EQ(r.field("rho_n").values, c.field("rho_n").values);
  EXPECT_TRUE(std::signbit(r.field("rho_n").values[2]));  // every bit
  EXPECT_EQ(r.state, c.state);
  EXPECT_EQ(r.series, c.series);
  EXPECT_THROW(r.field("v_n"), std::runtime_error);
  EXPECT_THROW(r.get("run"), std::runtime_error);
}

TEST_F(IoCheckpoint, RowsOfTheWrongSizeAndOtherFilesAreRejected) {
  sph::io::Checkpoint c;
  c.id = {0, 1};
  c.fields = {{"x_n", 3, {1, 2, 3}}};
  EXPECT_THROW(sph::io::write_checkpoint_rows(path("c.h5"), c, 0, 2), std::invalid_argument);
  some_series(path("series.h5"));
  try {
    sph::io::read_checkpoint(path("series.h5"));
    ADD_FAILURE() << "a series file read as a checkpoint";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("series.h5"), std::string::npos) << e.what();
  }
}

// A checkpoint of another format (format 2 stored the solver's state by position) is refused
// on reading, with both formats named, before a restart could touch the run folder.
TEST_F(IoCheckpoint, AnotherFormatIsRefused) {
  sph::io::Checkpoint c;
  c.id = {0};
  c.fields = {{"x_n", 1, {1.0}}};
  c.state = {{"solver.step", {1}}};
  const std::string file = path("checkpoint.h5");
  sph::io::write_checkpoint_rows(file, c, 0, 1);
  sph::io::write_checkpoint_state(file, c);
  ASSERT_NO_THROW(sph::io::read_checkpoint(file));
  {
    H5 f(H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(f.id, 0);
    H5 a(H5Aopen(f.id, "format", H5P_DEFAULT), H5Aclose);
    ASSERT_GE(a.id, 0);
    const std::int64_t old = 2;
    ASSERT_GE(H5Awrite(a.id, H5T_NATIVE_INT64, &old), 0);
  }
  try {
    sph::io::read_checkpoint(file);
    ADD_FAILURE() << "a format-2 checkpoint was read";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("format 2"), std::string::npos) << m;
    EXPECT_NE(m.find("reads format 5"), std::string::npos) << m;
  }
}

TEST_F(IoCheckpoint, SnapshotWriterContinuesAfterAStep) {
  const Particles a(3, 0.0), b(4, 1.0);
  {
    SnapshotWriter w(dir_.string());
    w.write(0.0, 0, a.fields());
    w.write(0.1, 10, b.fields());
    w.write(0.2, 20, a.fields());
  }
  {
    SnapshotWriter w(dir_.string(), nullptr, 0, 10);  // a restart from step 10
    w.write(0.25, 25, b.fields());                    // step 20 is gone, 25 is new
  }
  H5 f(H5Fopen(path("particles.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  EXPECT_GT(H5Lexists(f.id, "step_000000010", H5P_DEFAULT), 0);
  EXPECT_EQ(H5Lexists(f.id, "step_000000020", H5P_DEFAULT), 0);
  EXPECT_GT(H5Lexists(f.id, "step_000000025", H5P_DEFAULT), 0);
  std::ifstream in(path("particles.xdmf"));
  const std::string xdmf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(well_formed(xdmf));
  for (const char* g : {"step_000000000", "step_000000010", "step_000000025"})
    EXPECT_NE(xdmf.find(std::string("Name=\"") + g + "\""), std::string::npos) << g;
  EXPECT_EQ(xdmf.find("step_000000020"), std::string::npos);
  EXPECT_EQ(connectivity_slabs(xdmf), (std::vector<std::size_t>{3, 4, 4}));
  EXPECT_EQ(read_int64_dataset(path("particles.h5"), "/connectivity"), iota(4));
}
