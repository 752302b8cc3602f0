#pragma once
// Dotted scene keys on TOML tables, generic over the scene schema: "material.friction_angle",
// "baffles.height" (every row of an array of tables) and "baffles[0].height" (one row).
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

#include "scene/scene.hpp"

namespace study {

// "baffles[0].height" -> {baffles, 0}, {height}; nullopt when malformed (the scene's own form).
using KeyPart = sph::KeyPathPart;
inline std::optional<std::vector<KeyPart>> parse_key(std::string_view key) { return sph::parse_key_path(key); }

// The nodes a key addresses in `root`: one for a plain key, one per row for "rows.key".
// Empty when the key is not in the table (a missing part, an index past the end, or a
// path through a value).
std::vector<toml::node*> find_key(toml::table& root, std::string_view key);

// Sets every node `key` addresses to `value`. Returns false (and changes nothing) when the
// key is not in the table.
bool set_key(toml::table& root, std::string_view key, const toml::node& value);

// A TOML value as text, shortest round-trip doubles: 0.12, [1, 2], "a", {n = 0.75}.
std::string format_value(const toml::node& node);

// A number from a node (integer or float), nullopt otherwise.
std::optional<double> as_number(const toml::node* node);

}  // namespace study
