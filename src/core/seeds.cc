#include "core/seeds.h"

#include <stdexcept>
#include <string>

#include "core/hash.h"

namespace rcvs {

std::uint64_t StageSeed(std::int64_t base, std::string_view stream) {
  const auto b = static_cast<std::uint64_t>(base);
  if (stream == "render" || stream == "dataset" || stream == "synthesize" || stream == "verify.gamma") return b;
  if (stream == "train") return HashCounter(b, 0x7A41, 0) >> 11;
  if (stream == "synthesize.qmax") return b * 7919ull + 17;
  if (stream == "verify.model") return b + 101;
  if (stream == "verify.vision") return b + 202;
  // The calibration flights of the per-flight statement: a stream of its own, never the vision
  // campaign's starts or noise (docs/theory.md § Per-flight statement).
  if (stream == "verify.flights") return HashCounter(b, 0xF1167, 0) >> 11;
  throw std::invalid_argument("StageSeed: unknown stream '" + std::string(stream) + "'");
}

std::uint64_t DesignFlightSeed(std::int64_t base, int round) {
  return HashCounter(static_cast<std::uint64_t>(base), 0xDE516F, static_cast<std::uint64_t>(round)) >> 11;
}

}  // namespace rcvs
