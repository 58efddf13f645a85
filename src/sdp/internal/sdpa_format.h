// Conversion of a Program to SDPA's standard form, and the SDPA sparse file format (.dat-s).
//
// SDPA's primal (the "P" of its manual [1], §2):
//     minimise  Σᵢ cᵢ zᵢ   subject to   X = Σᵢ Fᵢ zᵢ − F₀ ⪰ 0   (block diagonal, z free).
// A program LMI M(x) = M₀ + Σⱼ xⱼ Mⱼ ⪰ 0 becomes one SDP block with F₀ = −M₀ and Fᵢ = the
// coefficient of zᵢ; an LP row e(x) ≥ 0 becomes one diagonal entry of the (single) LP block.
// Equalities are eliminated first (linear_elimination.h), so z is a subset of the program
// variables and x = offset + T z.  Each Fᵢ lists every (block, row ≤ col) entry once: the
// builder merges duplicate contributions itself because SDPA stores, not adds, repeated
// entries.  Constant blocks are checked here and dropped, unused variables are fixed at 0
// (or make the problem unbounded when they carry a cost).
#pragma once

#include <iosfwd>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/types.h"
#include "sdp/program.h"
#include "sdp/solver.h"

namespace rcvs::sdp::internal {

/// One nonzero of some Fᵢ: 0-based block, row ≤ col within the block (LP: row == col).
struct SdpaEntry {
  int block = 0;
  int row = 0;
  int col = 0;
  double value = 0.0;
};

enum class SdpaBlockKind { kSdp, kLp };

struct SdpaBlock {
  SdpaBlockKind kind = SdpaBlockKind::kSdp;
  int size = 0;                  ///< matrix order (SDP) or number of rows (LP)
  int lmi = -1;                  ///< kSdp: Program LMI index (−1 when read from a file)
  std::vector<int> linear_rows;  ///< kLp: Program linear-constraint index of each diagonal entry
};

/// What presolve decided without a solver (then the backends are not called).
struct PresolveOutcome {
  SolveStatus status = SolveStatus::kNotRun;
  std::string reason;             ///< one sentence, e.g. "LMI 'a' is constant and not PSD"
  std::vector<MatX> lmi_duals;    ///< kInfeasible: certificate per program LMI (0×0 = zero)
  VecX linear_duals;              ///< kInfeasible: per linear constraint (NaN = to be computed)
};

struct SdpaProblemData {
  SdpaProblemData() = default;
  explicit SdpaProblemData(const Program& program);

  int m = 0;                              ///< number of free variables z (SDPA's mDIM)
  std::vector<SdpaBlock> blocks;
  VecX c;                                 ///< size m
  std::vector<std::vector<SdpaEntry>> F;  ///< size m + 1; F[0] = F₀, F[i] goes with zᵢ (1-based i)
  double objective_constant = 0.0;        ///< program cost = cᵀz + objective_constant

  /// Program variables from z: x = x_offset + Σ x_map[j] (k, coef) coef·z_k (k 0-based).
  VecX x_offset;
  std::vector<std::vector<std::pair<int, double>>> x_map;
  std::vector<int> z_source;              ///< program variable behind each z (0-based)
  std::optional<PresolveOutcome> presolved;
  std::vector<std::string> comments;      ///< written as "* ..." header lines

  VecX ProgramPoint(const VecX& z) const;
  /// Structural checks SDPA would otherwise answer with exit(): block sizes, indices, sizes of
  /// c and F, finiteness.  nullopt when fine.
  [[nodiscard]] std::optional<std::string> Validate() const;
};

/// Sorts by (block, row, col), sums duplicates, drops exact zeros.
void NormalizeEntries(std::vector<SdpaEntry>& entries);

/// Writes `data` in SDPA sparse format (1-based indices, %.17g numbers so it round-trips).
void WriteSdpaStream(const SdpaProblemData& data, std::ostream& os);
/// Parses an SDPA sparse file (comments, free separators "{}(),", duplicates summed).
/// Throws InputError naming the file, line and what is wrong.
SdpaProblemData ReadSdpaFile(const std::string& path);

/// 'a', 'b', 'c': names for a message.
std::string JoinQuoted(const std::vector<std::string>& names);

}  // namespace rcvs::sdp::internal

// References
// [1] K. Fujisawa et al., "SDPA (SemiDefinite Programming Algorithm) User's Manual — Version
//     7.0.5", Research Report B-448, Tokyo Institute of Technology, 2008, §2 and §6 (file format).
