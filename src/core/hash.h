// The project's two hashes, in one place: a counter-based hash for random streams that must not
// depend on thread count or order (sensor noise, dataset draws, seeds), and FNV-1a for content
// (the stage cache's input hashes, the pose network file's checksum).
#pragma once

#include <cstdint>
#include <string_view>

namespace rcvs {

/// SplitMix64's finaliser of z + golden ratio: a bijection of 64-bit words with full avalanche.
inline std::uint64_t SplitMix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// HashCounter with its seed's word SplitMix64(seed) already worked out: many draws of one seed
/// (an image's sensor noise) then cost two finalisers each instead of three.
inline std::uint64_t HashCounterMixed(std::uint64_t mixed_seed, std::uint64_t counter, std::uint64_t draw) {
  return SplitMix64(SplitMix64(mixed_seed ^ counter) ^ (draw * 0xD1B54A32D192ED03ull));
}

/// 64-bit counter-based hash (SplitMix64 finaliser over a mix of the three words): the same
/// (seed, counter, draw) gives the same word on any thread, in any order.
inline std::uint64_t HashCounter(std::uint64_t seed, std::uint64_t counter, std::uint64_t draw) {
  return HashCounterMixed(SplitMix64(seed), counter, draw);
}

/// FNV-1a's 64-bit offset basis.
inline constexpr std::uint64_t kFnv64OffsetBasis = 14695981039346656037ull;

/// FNV-1a, 64 bits, of the bytes (`basis`: the offset basis; only a reader of old files passes
/// another one).
inline std::uint64_t Fnv1a64(std::string_view bytes, std::uint64_t basis = kFnv64OffsetBasis) {
  std::uint64_t h = basis;
  for (const unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace rcvs
