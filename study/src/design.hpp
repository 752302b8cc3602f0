#pragma once
// Design files (designs/*.toml): reading and checking them, and expanding them into cases.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <toml++/toml.h>

namespace study {

struct Axis {
  std::string key;    // a scene key ("baffles.height") or a rule ("rules.row_spacing")
  toml::array values;
};

struct Design {
  std::string source;        // the design file as named in errors
  std::string text;          // the design file's text (stored with the study)
  std::string name;          // [study] name
  std::string description;
  std::filesystem::path scene_path;  // [study] scene, relative to the design's folder (the first of several)
  std::vector<std::filesystem::path> scene_paths;  // [study] scene = [...]: every case runs on each
  std::vector<std::string> scene_names;            // as written in the design: the values of the `scene` axis
  toml::table set;           // "key" = value, every case
  std::vector<Axis> sweep;   // cartesian product
  std::vector<Axis> zip;     // vary together
  toml::table rules;
  std::vector<double> eq34_alpha;  // empty: no Eq. 34 comparison
  double eq34_beta = 90.0;         // deg
  int ranks = 1, jobs = 1, threads = 0;
  double timeout_s = 0;            // 0: none
  double critical_tolerance = 0.05;  // [report]: relative run-out change below which it stops falling
  int replicas = 1;                  // [replicas] count: runs of each case
  double replica_jitter = 1e-3;      // [replicas] jitter: replica k > 0 runs with resolution.jitter
                                     // = this and resolution.seed = k

  // The swept keys in order: "scene" first when there are several base scenes, then [sweep], [zip].
  std::vector<std::string> axis_keys() const;
};

// Reads design text; throws DesignError (exit 2) on any unknown key, empty axis, zip axes of
// unequal length, or a value of the wrong type.
Design parse_design(const std::string& text, const std::string& source,
                    const std::filesystem::path& design_dir);
Design load_design(const std::filesystem::path& path);

// A design file as named (relative to the current folder), else a bare name ("baffle-height",
// with or without ".toml") in designs/ of: the current folder, the nearest folder above it that
// holds designs/ (the project), and `project` (the source tree study was built from). The error
// names every place it looked.
std::filesystem::path find_design(const std::string& name, const std::filesystem::path& project);

struct CaseSpec {
  struct Param {
    std::string key;
    toml::array holder;  // one element: the value (toml nodes copy only inside containers)
    const toml::node& value() const { return *holder.get(0); }
  };
  std::vector<Param> params;  // the swept values, in axis order
  toml::table scene;  // base scene with [set], the axes and the rules applied
  std::string params_json() const;
};

// Expands a design over a base scene table: number of cases = product of the sweep lengths
// times the zip length. Checks that every key is in the scene, then applies the rules.
std::vector<CaseSpec> expand(const Design& d, const toml::table& base_scene);

// The Eq. 34 companion of a case with structures: the same scene without [[baffles]] and
// [[check_dams]], with a gauge at the first structure's distance. nullopt without structures.
// `gauge` receives the gauge's name.
std::optional<toml::table> companion_scene(const toml::table& scene, std::string& gauge);

// What the case's structures measure across for Eq. 34: a baffle's width, or the flume width
// for check dams (m); nullopt without structures.
std::optional<double> structure_width(const toml::table& scene);

}  // namespace study
