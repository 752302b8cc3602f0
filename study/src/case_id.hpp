#pragma once
// Case identity: the fully resolved scene in canonical form, and a short stable hash of it.
#include <functional>
#include <string>

#include <toml++/toml.h>

namespace study {

// TOML text with keys in sorted order at every level, no comments, shortest round-trip
// numbers: equal tables give equal bytes whatever order the keys were written in.
std::string canonical_toml(const toml::table& table);

// 12 hex digits of the 64-bit FNV-1a hash of the canonical text.
std::string case_id(const std::string& canonical_text);

// Applies the engine's defaults and derived values to a scene and validates it: scene TOML in,
// resolved scene table out; throws DesignError (naming the key) on a bad scene.
using Resolver = std::function<toml::table(const std::string& scene_text, const std::string& source)>;

// The engine's own scene library (sph::parse_scene + sph::to_toml): study links the parser,
// never the physics.
toml::table resolve_with_engine(const std::string& scene_text, const std::string& source);

}  // namespace study
