#pragma once
// The I/O layer: the only code that touches HDF5 or writes run files. The numerical core
// hands it plain arrays. Throws std::runtime_error with the file name on any I/O failure.
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <variant>
#include <vector>

namespace sph::io {

// series.h5: 1-D datasets that grow by one sample per output (DESIGN.md, "series.h5").
// Paths may contain groups ("gauges/g1/depth"); groups are created on first use.
// A row of another length than the dataset's first, or mixing append and append_row on one
// dataset, throws std::invalid_argument. set_attribute needs the object to exist already.
class SeriesWriter {
 public:
  explicit SeriesWriter(const std::string& path);  // truncates
  ~SeriesWriter();
  SeriesWriter(const SeriesWriter&) = delete;
  SeriesWriter& operator=(const SeriesWriter&) = delete;

  void append(const std::string& dataset, double value);
  // 2-D dataset (samples x row.size()); every row of one dataset has the same length.
  void append_row(const std::string& dataset, std::span<const double> row);
  // A double-array attribute on a dataset or group (created if missing).
  void set_attribute(const std::string& object, const std::string& name,
                     std::span<const double> values);
  void flush();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// particles.h5 + particles.xdmf: one group per snapshot (/step_000000123), XDMF 3 Polyvertex
// grids in a temporal collection, which ParaView opens. The XDMF file is rewritten (atomically)
// after every snapshot so that it is valid even if the run stops early; it appears with the
// first snapshot. particles.h5 also holds /connectivity (0..N-1), which the grids' topologies
// point into. Fields of the wrong size, a repeated or negative step, or a non-finite time
// throw std::invalid_argument.
struct ParticleFields {
  std::span<const double> position;     // n x 3, interleaved (x, y, z)
  std::span<const double> velocity;     // n x 3
  std::span<const double> density;      // n
  std::span<const double> pressure;     // n
  std::span<const double> strain_rate;  // n, |gamma_dot| = sqrt(1/2 gamma:gamma)
};

//
// Parallel runs open the file collectively (parallel HDF5, MPI-IO driver): every rank of the
// communicator constructs the writer with `mpi_comm` (a pointer to the MPI_Comm, from the
// parallel layer) and calls write_collective with its own particles, rows
// [offset, offset + n) of `total`; an `id` dataset (int64) says which particle each row is.
// Rank 0 writes the XDMF file.
class SnapshotWriter {
 public:
  explicit SnapshotWriter(const std::string& dir, const void* mpi_comm = nullptr, int rank = 0);
  ~SnapshotWriter();
  SnapshotWriter(const SnapshotWriter&) = delete;
  SnapshotWriter& operator=(const SnapshotWriter&) = delete;

  void write(double time, std::int64_t step, const ParticleFields& fields);
  void write_collective(double time, std::int64_t step, const ParticleFields& fields,
                        std::span<const std::int64_t> ids, std::uint64_t offset, std::uint64_t total);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// summary.toml: one bare dotted key per line, in insertion order
// (gauge.g1.max_depth_m = 0.081). Strings are quoted; doubles are written in their shortest
// round-trip form, always as TOML floats ("100.0"). A non-finite double, a duplicate key, or a
// key that is both a value and a table throws std::invalid_argument naming the key.
using SummaryValue = std::variant<std::int64_t, double, std::string, bool>;
struct SummaryEntry {
  std::string key;
  SummaryValue value;
};
void write_summary(const std::string& path, const std::vector<SummaryEntry>& entries);

// Writes text to a file atomically (tmp + rename), for resolved.toml and summary.toml.
void write_text_file(const std::string& path, const std::string& text);

}  // namespace sph::io
