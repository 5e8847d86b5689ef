// Small, reproducible random-number helpers shared by every simulator and trainer: the
// same seed gives the same draws on every platform and thread count (std::mt19937_64's
// sequence is fixed by the standard; std::uniform_real_distribution's is not, so the
// draws below are written out).
#ifndef VSL_SRC_UTIL_RANDOM_H_
#define VSL_SRC_UTIL_RANDOM_H_

#include <cmath>
#include <cstdint>
#include <random>

namespace vsl {

// SplitMix64 (Steele, Lea & Flood 2014, "Fast splittable pseudorandom number generators"):
// the output of a SplitMix64 generator whose state was z. Decorrelates derived seeds (a
// noise stream, a sampling generator) from the seed they come from.
inline uint64_t SplitMix64(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// 53 random bits as a double in [0, 1).
inline double Unit(uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }

// U[a, b) from one draw of g.
inline double UniformIn(std::mt19937_64& g, double a, double b) { return a + (b - a) * Unit(g()); }

// Standard normal by Box-Muller from two draws, without a cached second value, so the
// generator is the whole noise state (exact save/restore).
inline double StandardNormal(std::mt19937_64& g) {
  const double u1 = (static_cast<double>(g() >> 11) + 1.0) * 0x1.0p-53;  // (0, 1]
  const double u2 = Unit(g());
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

}  // namespace vsl

#endif  // VSL_SRC_UTIL_RANDOM_H_
