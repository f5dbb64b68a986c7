#pragma once
/// \file
/// Seeding. One seed per run; every world, network initialisation and sampler derives its own
/// generator from (seed, stream index) through SplitMix64, so results depend only on the seed
/// and the thread count never changes which numbers a world sees.
#include <cstdint>
#include <cmath>
#include <random>

namespace elemental {

/// SplitMix64 finaliser: a well-mixed 64-bit hash of one value.
constexpr std::uint64_t splitmix64(std::uint64_t x) noexcept {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

/// The seed of stream `index` of a run seeded with `seed` (streams: env index, or a named purpose).
constexpr std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t index) noexcept {
    return splitmix64(splitmix64(seed) ^ splitmix64(index + 0x632BE59BD9B4E019ull));
}

/// The generator used everywhere: fast, small state, and reproducible across platforms.
using rng = std::mt19937_64;

/// Uniform float in [lo, hi) computed from the generator's raw bits (std::uniform_real_distribution
/// is implementation-defined; this is not).
inline float uniform(rng& g, float lo, float hi) noexcept {
    const double u = static_cast<double>(g() >> 11) * (1.0 / 9007199254740992.0);
    return lo + static_cast<float>(u) * (hi - lo);
}

/// Standard normal via Box-Muller on our own uniforms (again, reproducible across libstdc++/libc++).
inline float normal(rng& g) noexcept {
    double u1 = static_cast<double>(g() >> 11) * (1.0 / 9007199254740992.0);
    const double u2 = static_cast<double>(g() >> 11) * (1.0 / 9007199254740992.0);
    if (u1 < 1e-300) u1 = 1e-300;
    return static_cast<float>(std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2));
}

} // namespace elemental
