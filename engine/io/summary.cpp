// summary.toml and the atomic write of text files.
#include "io/output.hpp"
#include "io/hdf5.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace sph::io {
namespace {

std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\b': out += "\\b"; break;
      case '\t': out += "\\t"; break;
      case '\n': out += "\\n"; break;
      case '\f': out += "\\f"; break;
      case '\r': out += "\\r"; break;
      default:
        if (u < 0x20 || u == 0x7f) {
          out += fmt::format("\\u{:04X}", static_cast<unsigned>(u));
        } else {
          out += c;  // UTF-8 passes through unchanged
        }
    }
  }
  out += '"';
  return out;
}

// Shortest round-trip form; a value that prints like an integer ("100") gets ".0" so that TOML
// still reads it as a float.
std::string toml_double(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

bool bare_key_char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-';
}

// A dotted key of bare parts: "gauge.g1.max_depth_m".
bool valid_dotted_key(std::string_view key) {
  if (key.empty() || key.front() == '.' || key.back() == '.') return false;
  char prev = '\0';
  for (const char c : key) {
    if (c == '.') {
      if (prev == '.') return false;
    } else if (!bare_key_char(c)) {
      return false;
    }
    prev = c;
  }
  return true;
}

}  // namespace

void write_summary(const std::string& path, const std::vector<SummaryEntry>& entries) {
  std::set<std::string_view> keys;
  for (const SummaryEntry& e : entries) {
    if (!valid_dotted_key(e.key)) {
      throw std::invalid_argument(fmt::format(
          "summary '{}': key '{}' is not a dotted key of [A-Za-z0-9_-] parts", path, e.key));
    }
    if (!keys.insert(e.key).second) {
      throw std::invalid_argument(fmt::format("summary '{}': duplicate key '{}'", path, e.key));
    }
  }
  // "a.b = 1" and "a.b.c = 2" cannot both hold: a.b would be a value and a table.
  for (const std::string_view key : keys) {
    for (std::size_t dot = key.find('.'); dot != std::string_view::npos;
         dot = key.find('.', dot + 1)) {
      if (keys.contains(key.substr(0, dot))) {
        throw std::invalid_argument(fmt::format("summary '{}': key '{}' is both a value and "
                                                "a table (prefix of '{}')",
                                                path, key.substr(0, dot), key));
      }
    }
  }

  std::string text;
  for (const SummaryEntry& e : entries) {
    const std::string value = std::visit(
        [&](const auto& v) -> std::string {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, double>) {
            if (!std::isfinite(v)) {
              throw std::invalid_argument(fmt::format(
                  "summary '{}': key '{}' is not a finite number ({})", path, e.key, v));
            }
            return toml_double(v);
          } else if constexpr (std::is_same_v<T, bool>) {
            return v ? "true" : "false";
          } else if constexpr (std::is_same_v<T, std::string>) {
            return toml_string(v);
          } else {
            return fmt::format("{}", v);
          }
        },
        e.value);
    text += fmt::format("{} = {}\n", e.key, value);
  }
  write_text_file(path, text);
}

void write_text_file(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  const auto fail = [&](std::string_view what, int err) {
    std::remove(tmp.c_str());
    throw std::runtime_error(
        fmt::format("cannot write '{}': {} of '{}' failed: {}", path, what, tmp,
                    std::strerror(err)));
  };
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) fail("open", errno);
  if (std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fflush(f) != 0 ||
      ::fsync(fileno(f)) != 0) {
    const int err = errno;
    std::fclose(f);
    fail("write", err);
  }
  if (std::fclose(f) != 0) fail("close", errno);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) fail("rename", errno);
}

}  // namespace sph::io
