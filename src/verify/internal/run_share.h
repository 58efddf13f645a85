// A Monte Carlo campaign split over the ranks of a job (`rcvs verify` under mpirun,
// docs/sweep.md § Verify on several ranks): rank q of N runs r = q, q + N, q + 2N, … with the
// same per-run seeds as one process, and the records of every run are gathered on rank 0 in run
// order, so its statistics come from bitwise the records one process would have computed.
#pragma once

#include <vector>

#include "verify/internal/closed_loop.h"

namespace rcvs::verify::internal {

class RunShare {
 public:
  explicit RunShare(const MonteCarloOptions& opt);
  int ranks() const { return ranks_; }
  int count() const;        ///< runs of this rank
  int run(int i) const;     ///< this rank's i-th run index
  /// On rank 0, (*runs)[r] of every run r another rank computed replaces the placeholder there;
  /// on the other ranks `runs` keeps only their own records.  No-op on one rank.
  void Gather(std::vector<LoopRun>* runs) const;

 private:
  const Cluster* job_ = nullptr;
  int runs_ = 0, rank_ = 0, ranks_ = 1;
};

}  // namespace rcvs::verify::internal
