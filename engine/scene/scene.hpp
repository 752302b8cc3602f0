#pragma once
// Scene description: the parsed, validated and defaulted contents of a scene TOML file
// and the reference of its keys. The schema (every key's unit, range and meaning) is
// scene/schema.hpp, the defaults are the initialisers below; reading and validation, --set
// overrides and writing live in the units beside it.
#include <array>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace sph {

// Bad input of any kind: the message is one line naming the key, the value and what was
// expected. main() turns it into exit code 2.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum class MaterialModel { granular, newtonian };
enum class WallKind { no_slip, free_slip, coulomb, open };
enum class ModelChoice { automatic, full };

struct RunConfig {
  int dimension = 2;              // 2 (plane strain, x-z) or 3
  ModelChoice model = ModelChoice::automatic;
  bool measure_runout = true;     // false: model = auto crops a flume past its last structure or probe
  double crop_margin = 0.5;       // m past the last structure or probe (at least 8h)
  double end_time = 1.0;          // s
  double output_interval = 0.01;  // s, series.h5 sampling
  double load_interval = 0.001;   // s, structure loads measured this often (at two consecutive steps); 0 = at the sample
  double load_window = 0.05;      // s, the impact load is the largest trailing mean of the loads over this
  double snapshot_interval = 0.1; // s, particles.h5 snapshots; 0 = none but the last
  double checkpoint_interval = 0.0;  // s of simulated time between checkpoint.h5 writes; 0 = only on SIGTERM
  bool stop_at_rest = false;
  double rest_fraction = 0.01;    // E_K below this fraction of its peak ...
  double rest_hold = 0.2;         // ... for this long, s
  double runout_quantile = 0.01;  // run-out: the distance past which this fraction of the volume lies

  bool operator==(const RunConfig&) const = default;
};

struct ResolutionConfig {
  double dx = 0.01;        // m, initial particle spacing
  double h_factor = 1.75;  // h = h_factor * dx
  double jitter = 0.0;     // initial material lattice displaced by at most jitter * dx
  int seed = 0;            // of that displacement

  bool operator==(const ResolutionConfig&) const = default;
};

struct MaterialConfig {
  MaterialModel model = MaterialModel::granular;
  double density = 1680.0;        // kg/m3, rho0
  double friction_angle = 27.5;   // deg, phi (granular)
  double cohesion = 0.0;          // Pa (granular)
  double viscosity = 0.0;         // Pa s, eta0 (granular) or the Newtonian viscosity

  bool operator==(const MaterialConfig&) const = default;
};

struct NumericsConfig {
  double sound_speed = 35.0;          // m/s, c in Eq. 15
  double cfl = 0.2;                   // C_CFL in Eq. 27
  double artificial_viscosity = 0.04; // alpha_pi in Eq. 10
  double density_diffusion = 0.1;     // delta in Eq. 9
  bool shifting = true;               // Eqs. 28-33
  double shifting_threshold = 0.8;    // W~ threshold of Eq. 33
  double shifting_surface = 0.95;     // W~ below which the shift keeps its tangential part only
  double shifting_coefficient = 1.0;  // scales Eq. 28 (2.0 gives Sun et al.'s V_j form)
  double strain_rate_floor = 1e-9;    // 1/s, guard of gamma/|gamma| in Eq. 20
  int boundary_layers = 0;            // virtual-particle layers; 0 = enough to cover 2h
  bool structure_contact = true;      // baffles and check dams push out material that got in
  double density_bound = 0.5;         // watchdog: rho must stay in [(1-b) rho0, (1+b) rho0]
  bool tension_cutoff = true;         // granular: rho >= rho0, so p >= 0 (no tension)
  bool sleep = false;                 // material at rest with its neighbours is not computed
  double sleep_speed = 0.01;          // sleep speed, as a fraction of the run's peak speed
  double sleep_time = 0.05;           // s the particle and its neighbours stay below it first

  bool operator==(const NumericsConfig&) const = default;
};

struct GravityConfig {
  double g = 9.81;     // m/s2
  double angle = 0.0;  // deg, tilt in the x-z plane: g = g (sin a, 0, -cos a)

  bool operator==(const GravityConfig&) const = default;
};

struct TankConfig {
  double length = 1.0;  // m, x
  double width = 0.1;   // m, y (3D only)
  double height = 1.0;  // m, z
  WallKind floor = WallKind::no_slip;      // no_slip | free_slip | coulomb
  double floor_friction_angle = 21.8;      // deg, coulomb floor only
  WallKind walls = WallKind::free_slip;    // no_slip | free_slip | open
  bool periodic_x = false;

  bool operator==(const TankConfig&) const = default;
};

struct BlockConfig {
  std::array<double, 3> min{};  // m, (x, y, z); y is ignored in 2D
  std::array<double, 3> max{};
  std::array<double, 3> velocity{};  // m/s, initial velocity of the block

  bool operator==(const BlockConfig&) const = default;
};

struct GaugeConfig {
  std::string name;
  double distance = 0.0;  // m: along the tank from x = 0, or along the flume from the gate

  bool operator==(const GaugeConfig&) const = default;
};

// The paper's flume (Sec. 3, Fig. 4), in the flume-aligned frame: x downslope from the
// container gate, y across, z normal to the bed. At x = length the flume meets a horizontal
// run-out region.
struct FlumeConfig {
  double slope = 26.0;          // deg, to the horizontal
  double length = 5.0;          // m, gate to toe
  double width = 0.2;           // m
  double wall_height = 0.5;     // m, normal to the bed
  double runout_length = 2.0;   // m, horizontal run-out region past the toe
  WallKind floor = WallKind::no_slip;    // no_slip | coulomb
  double floor_friction_angle = 21.8;    // deg, coulomb floor only
  WallKind walls = WallKind::free_slip;  // free_slip | no_slip | coulomb
  double wall_friction_angle = 21.8;     // deg, coulomb walls only

  bool operator==(const FlumeConfig&) const = default;
};

// The box upstream of the gate (x in [-length, 0]) that holds the material, whose free
// surface is horizontal in the global frame.
struct ContainerConfig {
  double length = 0.8;    // m, along the flume
  double volume = 0.0595; // m3
  double height = 1.0;    // m, normal to the bed

  bool operator==(const ContainerConfig&) const = default;
};

// One row of baffles: boxes standing normal to the bed, upstream face at `distance`.
struct BaffleRowConfig {
  double distance = 0.0;   // m, from the gate to the upstream face
  double height = 0.0;     // m
  double width = 0.0;      // m, across the flume
  double thickness = 0.0;  // m, along the flow
  std::vector<double> centres;  // m, y of each baffle

  bool operator==(const BaffleRowConfig&) const = default;
};

struct CheckDamConfig {
  double distance = 0.0;   // m, from the gate to the upstream face
  double height = 0.0;     // m
  double thickness = 0.0;  // m, along the flow; the dam spans the full width

  bool operator==(const CheckDamConfig&) const = default;
};

struct FlowPlaneConfig {
  std::string name;
  double distance = 0.0;  // m, from the gate

  bool operator==(const FlowPlaneConfig&) const = default;
};

enum class GeometryKind { tank, flume };

struct Scene {
  RunConfig run;
  ResolutionConfig resolution;
  MaterialConfig material;
  NumericsConfig numerics;
  GravityConfig gravity;
  TankConfig tank;
  std::vector<BlockConfig> blocks;
  std::vector<GaugeConfig> gauges;
  GeometryKind geometry = GeometryKind::tank;
  FlumeConfig flume;
  ContainerConfig container;
  std::vector<BaffleRowConfig> baffles;
  std::vector<CheckDamConfig> check_dams;
  std::vector<FlowPlaneConfig> flow_planes;
  std::string name;  // scene file stem

  bool operator==(const Scene&) const = default;
};

// Parses TOML text; `overrides` are "dotted.key=value" strings from --set, applied before
// validation. Throws InputError on any unknown key, wrong type or out-of-range value.
// `source_name` starts every error message; the returned scene's `name` is left empty.
// An override value is read as a TOML value (30, 2.5e-3, true, "free-slip", [0, 0, 0]); a bare
// word that is not TOML (free-slip) is taken as a string. Keys may index arrays of tables
// (blocks[0].max); the index one past the last entry appends a new entry.
Scene parse_scene(const std::string& toml_text, const std::vector<std::string>& overrides,
                  const std::string& source_name);
// Reads the file at `path` and parses it with `path` as the source name; `name` = file stem.
Scene load_scene(const std::string& path, const std::vector<std::string>& overrides);

// A dotted key, as --set and the study's designs write it: "blocks[0].max" -> {blocks, 0},
// {max}; nullopt when malformed (a part that is not a bare TOML key, a bad index).
struct KeyPathPart {
  std::string name;
  std::optional<std::size_t> index;
};
std::optional<std::vector<KeyPathPart>> parse_key_path(std::string_view key);

// The resolved scene as TOML text: every key, defaults included (written as resolved.toml).
std::string to_toml(const Scene& scene);

// The unit of a dotted scene key from the schema ("baffles.height", "baffles[0].height" ->
// "m"); empty for a key without one or an unknown key.
std::string key_unit(std::string_view key);

// The reference of every scene key as Markdown (docs/user/scenes.md): per table, each key's
// unit, default, allowed values and meaning, from the schema that reading uses.
std::string keys_markdown();

// Levenshtein distance between two words, for "did you mean" hints.
std::size_t edit_distance(std::string_view a, std::string_view b);

}  // namespace sph
