#pragma once
// Fields travel as doubles: a value of a trivially copyable type of 8k bytes is k words.
#include <cstring>
#include <type_traits>
#include <vector>

namespace sph::parallel {

template <class T>
constexpr std::size_t words() {
  static_assert(sizeof(T) % sizeof(double) == 0, "pack: size must be a multiple of 8 bytes");
  return sizeof(T) / sizeof(double);
}

template <class T>
void pack(std::vector<double>& buf, const T& v) {
  const std::size_t n = buf.size();
  buf.resize(n + words<T>());
  std::memcpy(buf.data() + n, &v, sizeof(T));
}

template <class T>
const double* unpack(const double* p, T& v) {
  std::memcpy(static_cast<void*>(&v), p, sizeof(T));
  return p + words<T>();
}

}  // namespace sph::parallel
