#pragma once
// The I/O layer: the only code that touches HDF5 or writes run files. The numerical core
// hands it plain arrays. Throws std::runtime_error with the file name on any I/O failure.
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <variant>
#include <vector>

namespace sph::io {

// series.h5: 1-D datasets that grow by one sample per output.
// Paths may contain groups ("gauges/g1/depth"); groups are created on first use.
// A row of another length than the dataset's first, or mixing append and append_row on one
// dataset, throws std::invalid_argument. set_attribute needs the object to exist already.
//
// The writer keeps what it wrote (data()), so that a checkpoint can hold the series so far; a
// restarted run starts a new file with them (the `start` argument).
//
// flush() after each complete sample keeps the file readable if the process dies (SIGKILL):
// the file then holds every sample up to the last flush, all datasets of equal length.
struct SeriesData {
  struct Dataset {
    std::size_t cols = 0;  // 0: 1-D; else a 2-D dataset of rows of this length
    std::vector<double> values;
    bool operator==(const Dataset&) const = default;
  };
  std::map<std::string, Dataset> datasets;  // by path, without a leading '/'
  std::map<std::string, std::map<std::string, std::vector<double>>> attributes;  // object, name
  bool operator==(const SeriesData&) const = default;
};

class SeriesWriter {
 public:
  // Truncates `path`, then writes `start` into it.
  explicit SeriesWriter(const std::string& path, const SeriesData& start = {});
  const SeriesData& data() const;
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
// point into. Besides the fields handed in, each snapshot holds `speed` = |velocity| (derived
// here) and `id` (int64), which particle each row is. Fields of the wrong size, a repeated or
// negative step, or a non-finite time throw std::invalid_argument.
struct ParticleFields {
  std::span<const double> position;     // n x 3, interleaved (x, y, z)
  std::span<const double> velocity;     // n x 3
  std::span<const double> density;      // n
  std::span<const double> pressure;     // n
  std::span<const double> strain_rate;  // n, |gamma_dot| = sqrt(1/2 gamma:gamma)
  std::span<const std::int64_t> id;     // n
};

//
// Parallel runs open the file collectively (parallel HDF5, MPI-IO driver): every rank of the
// communicator constructs the writer with `mpi_comm` (a pointer to the MPI_Comm, from the
// parallel layer) and calls write_collective with its own particles, rows
// [offset, offset + n) of `total`. Rank 0 writes the XDMF file.
//
// A restarted run passes the step of its checkpoint as `continue_after`: an existing
// particles.h5 is then kept with its snapshots up to that step (later ones are deleted); one
// that cannot be opened throws, naming it. Without one, or with -1, the file is new.
class SnapshotWriter {
 public:
  explicit SnapshotWriter(const std::string& dir, const void* mpi_comm = nullptr, int rank = 0,
                          std::int64_t continue_after = -1);
  ~SnapshotWriter();
  SnapshotWriter(const SnapshotWriter&) = delete;
  SnapshotWriter& operator=(const SnapshotWriter&) = delete;

  void write(double time, std::int64_t step, const ParticleFields& fields);
  void write_collective(double time, std::int64_t step, const ParticleFields& fields, std::uint64_t offset,
                        std::uint64_t total);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// boundary.h5 + boundary.xdmf: the fixed virtual particles of the floors, walls and
// structures, written once by one process (they never move). Datasets /position (n x 3, the
// frame of particles.h5), /structure (int32, an index into `names`) and /connectivity
// (0..n-1, for the Polyvertex topology); attributes of /structure: count and name_0,
// name_1, ... (the mapping); of /: global_rotation_y_deg, the rotation about y that takes the
// stored frame to the global one (x horizontal, z up). Sizes that do not match, or an index
// outside the names, throw std::invalid_argument.
struct BoundaryParticles {
  std::vector<double> position;         // n x 3
  std::vector<std::int32_t> structure;  // n
  std::vector<std::string> names;
  double global_rotation_y_deg = 0.0;
};
void write_boundary(const std::string& dir, const BoundaryParticles& b);

// view.py beside particles.xdmf: a ParaView script (pvpython view.py, or Run Script in the GUI's
// Python shell) that shows the flow coloured by speed and the boundary coloured by structure,
// rotated into the global frame and, for a strip, reflected across its mirror planes to the
// whole width. The run's numbers are written into it.
struct ViewSettings {
  std::string scene;
  std::string model;              // "2d", "strip", "full" (summary model.kind), "tank"
  int strips = 1;                 // strip: the simulated width is 1/strips of the whole
  double strip_width = 0.0;       // m, the simulated width (strip)
  double rotation_y_deg = 0.0;    // stored frame -> global frame
  std::vector<std::string> names; // boundary.h5's structure index -> name
};
void write_view_script(const std::string& dir, const ViewSettings& v);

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

// checkpoint.h5: what a run needs to continue exactly.
//   /particles/id (int64) and /particles/NAME (rows x cols doubles): one row per material
//       particle, rows in rank order, written collectively by all ranks like snapshots;
//   /state/NAME: small double arrays, the solver's and the probes' state;
//   /series/PATH: series.h5 so far, with its attributes;
//   attributes of /: format (3), scene (the resolved scene TOML), scene_name.
struct CheckpointField {
  std::string name;
  std::size_t cols = 1;
  std::vector<double> values;  // rows x cols
};
struct Checkpoint {
  std::string scene, scene_name;
  std::vector<std::int64_t> id;
  std::vector<CheckpointField> fields;
  std::map<std::string, std::vector<double>> state;
  SeriesData series;
  // The field or state entry of that name; throws std::runtime_error naming it if missing.
  const CheckpointField& field(const std::string& name) const;
  const std::vector<double>& get(const std::string& name) const;
};
// Writing takes three calls, so that a kill at any moment leaves the previous checkpoint
// whole: every rank calls write_checkpoint_rows on a temporary name with its rows
// [offset, offset + id.size()) of `total` (collective with `mpi_comm`, as SnapshotWriter);
// once every rank has returned, rank 0 adds the rest with write_checkpoint_state and moves
// the file into place with replace_file.
void write_checkpoint_rows(const std::string& path, const Checkpoint& local, std::uint64_t offset,
                           std::uint64_t total, const void* mpi_comm = nullptr);
void write_checkpoint_state(const std::string& path, const Checkpoint& c);
// Every row. Throws std::runtime_error naming the file and object on any failure.
Checkpoint read_checkpoint(const std::string& path);
// Flushes `from` to the disk and renames it to `to` (atomic on one file system).
void replace_file(const std::string& from, const std::string& to);

}  // namespace sph::io
