// The scene a restart continues with: the checkpoint's, with the few keys a restart may change.
#include <string>
#include <vector>

#include <fmt/format.h>

#include "io/output.hpp"
#include "scene/scene.hpp"
#include "sim/simulation.hpp"

namespace sph {

Scene restart_scene(const io::Checkpoint& checkpoint, const std::vector<std::string>& overrides,
                    const std::string& source) {
  const Scene was = parse_scene(checkpoint.scene, {}, source);
  Scene s = parse_scene(checkpoint.scene, overrides, source);
  s.name = checkpoint.scene_name;
  Scene same = s;
  same.name = was.name;
  same.run.end_time = was.run.end_time;
  same.run.checkpoint_interval = was.run.checkpoint_interval;
  same.run.snapshot_interval = was.run.snapshot_interval;
  if (!(same == was)) {
    std::string sets;
    for (const auto& o : overrides) sets += (sets.empty() ? "" : " ") + o;
    throw InputError(fmt::format("{}: --set {}: expected only run.end_time, run.checkpoint_interval or "
                                 "run.snapshot_interval to change on a restart (the rest is the "
                                 "checkpoint's scene)", source, sets));
  }
  return s;
}

}  // namespace sph
