// The random streams of a run, each derived from the scenario's seeds.base by StageSeed: the
// whole derivation in one table.  The streams whose seed is base itself draw through their own
// counters (render: per pixel and image; dataset: per split; synthesize: per interval; the γ
// re-check: seed·31 + 7), so none repeats another's numbers.  The formulas are the ones the
// stages used before the table existed, so a run is bitwise what it was.
#pragma once

#include <cstdint>
#include <string_view>

namespace rcvs {

/// The seed of `stream` for seeds.base = `base`:
///   "render"        base                          (sensor noise, per image by its own counter)
///   "dataset"       base                          (per split: HashCounter(base, 0x5EED0000 + split, 0))
///   "train"         HashCounter(base, 0x7A41, 0) >> 11   (< 2^53: exact in a double)
///   "synthesize"    base                          (the M-problem's samples, seed·1000003 + interval)
///   "synthesize.qmax"  base·7919 + 17             (Q_max's field-of-view samples)
///   "verify.gamma"  base                          (the γ re-check's samples)
///   "verify.model"  base + 101                    (the model-error Monte Carlo)
///   "verify.vision" base + 202                    (vision in the loop)
/// Throws std::invalid_argument naming an unknown stream.
std::uint64_t StageSeed(std::int64_t base, std::string_view stream);

/// The design flights' stream of round `round` (docs/funnel.md § Margins from design flights):
/// each round's pilots are fresh draws, never another round's, the vision campaign's or the
/// calibration flights' (so the flights that calibrate a funnel are independent of the flights
/// that chose its margins).
std::uint64_t DesignFlightSeed(std::int64_t base, int round);

}  // namespace rcvs
