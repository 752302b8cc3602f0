#pragma once
// One fatal-error path for study: typed exceptions raised while reading input
// and caught in main. DesignError is bad input (exit 2): one line naming the key, the value
// and what was expected.
#include <stdexcept>
#include <string>
#include <string_view>

#include <fmt/format.h>

namespace study {

struct DesignError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// "SOURCE: KEY = VALUE: expected EXPECTED", the format sph uses for bad scenes.
[[noreturn]] inline void fail(std::string_view source, std::string_view key,
                              std::string_view value, std::string_view expected) {
  throw DesignError(fmt::format("{}: {} = {}: expected {}", source, key, value, expected));
}

}  // namespace study
