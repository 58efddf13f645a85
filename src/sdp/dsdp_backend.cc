// DSDP 5.8 backend (the second, independent solver used for cross-checks).  The only file
// that includes DSDP headers.
//
// DSDP solves the dual form [1]:  maximise bᵀy  s.t.  C − Σᵢ Aᵢ yᵢ ⪰ 0  (y free).
// With y = z, b = −c, Aᵢ = −Fᵢ and C = −F₀ this is exactly our SDPA-form problem
// min cᵀz s.t. Σ Fᵢzᵢ − F₀ ⪰ 0, so our objective is −bᵀy and DSDP's primal matrix X is our
// dual Y.  SDP data go in DSDP's packed lower-triangular format (entry (r, c), r ≥ c, at
// index r(r+1)/2 + c); LP rows go in DSDP's LP cone (column-compressed, column 0 = C).
// DSDP keeps pointers to the data arrays instead of copying them, so they live in `Storage`
// until DSDPDestroy.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <fcntl.h>
#include <unistd.h>

extern "C" {
#include <dsdp/dsdp5.h>
}

#include <algorithm>
#include <chrono>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "sdp/internal/sdpa_format.h"
#include "sdp/internal/solve_common.h"
#include "sdp/internal/status_mapping.h"
#include "sdp/solver.h"

#include <fcntl.h>
#include <unistd.h>

#include <cstdio>

namespace {
// Points file descriptor 1 at /dev/null for its lifetime (C stdio output of a library we cannot
// configure).  Solves are serialised by the backend's lock, so this never overlaps another solve.
class StdoutSilencer {
 public:
  explicit StdoutSilencer(bool active) {
    if (!active) return;
    std::fflush(stdout);
    saved_ = ::dup(1);
    const int devnull = ::open("/dev/null", O_WRONLY);
    if (saved_ >= 0 && devnull >= 0) ::dup2(devnull, 1);
    if (devnull >= 0) ::close(devnull);
  }
  ~StdoutSilencer() {
    if (saved_ < 0) return;
    std::fflush(stdout);
    ::dup2(saved_, 1);
    ::close(saved_);
  }
  StdoutSilencer(const StdoutSilencer&) = delete;
  StdoutSilencer& operator=(const StdoutSilencer&) = delete;

 private:
  int saved_ = -1;
};
}  // namespace

namespace rcvs::sdp {
namespace {

using internal::DsdpSolutionType;
using internal::DsdpStopReason;

static_assert(static_cast<int>(DSDP_CONVERGED) == static_cast<int>(DsdpStopReason::kConverged));
static_assert(static_cast<int>(DSDP_INFEASIBLE_START) == static_cast<int>(DsdpStopReason::kInfeasibleStart));
static_assert(static_cast<int>(DSDP_SMALL_STEPS) == static_cast<int>(DsdpStopReason::kSmallSteps));
static_assert(static_cast<int>(DSDP_INDEFINITE_SCHUR_MATRIX) ==
              static_cast<int>(DsdpStopReason::kIndefiniteSchurMatrix));
static_assert(static_cast<int>(DSDP_MAX_IT) == static_cast<int>(DsdpStopReason::kMaxIterations));
static_assert(static_cast<int>(DSDP_NUMERICAL_ERROR) == static_cast<int>(DsdpStopReason::kNumericalError));
static_assert(static_cast<int>(DSDP_UPPERBOUND) == static_cast<int>(DsdpStopReason::kUpperBound));
static_assert(static_cast<int>(DSDP_USER_TERMINATION) == static_cast<int>(DsdpStopReason::kUserTermination));
static_assert(static_cast<int>(CONTINUE_ITERATING) == static_cast<int>(DsdpStopReason::kContinueIterating));
static_assert(static_cast<int>(DSDP_PDUNKNOWN) == static_cast<int>(DsdpSolutionType::kUnknown));
static_assert(static_cast<int>(DSDP_PDFEASIBLE) == static_cast<int>(DsdpSolutionType::kPdFeasible));
static_assert(static_cast<int>(DSDP_UNBOUNDED) == static_cast<int>(DsdpSolutionType::kUnbounded));
static_assert(static_cast<int>(DSDP_INFEASIBLE) == static_cast<int>(DsdpSolutionType::kInfeasible));

// DSDP 5.8 keeps global state (its event log, "Timing error: … Call begin without calling
// end") and crashes when two solves run in different threads (measured), so each DSDP object
// lives and dies under this lock: concurrent Solve calls are safe but serialised.
std::mutex& DsdpMutex() {
  static std::mutex m;
  return m;
}

struct Storage {
  // std::deque: growing it never moves the arrays DSDP already points into.
  std::deque<std::vector<int>> sdp_index;
  std::deque<std::vector<double>> sdp_value;
  std::vector<int> lp_begin, lp_row;
  std::vector<double> lp_value;
};

struct DsdpDeleter {
  void operator()(DSDP_C* p) const {
    if (p != nullptr) DSDPDestroy(p);
  }
};

// A failing DSDP call: stop and report which one.
struct DsdpCallFailed {
  std::string call;
  int code;
};
void Check(int code, const char* call) {
  if (code != 0) throw DsdpCallFailed{call, code};
}

class DsdpBackend final : public internal::ScaledBackend {
 public:
  std::string name() const override { return "dsdp"; }

 private:
  void SolveScaled(const internal::SdpaProblemData& scaled, const internal::SdpaProblemData& data,
                   const internal::Scaling& scaling, const SolverOptions& options,
                   internal::RawOutcome& raw) const override {
    std::lock_guard<std::mutex> lock(DsdpMutex());
    internal::SetBlasThreads(options.blas_threads);
    DsdpStopReason reason = DsdpStopReason::kContinueIterating;
    DsdpSolutionType type = DsdpSolutionType::kUnknown;
    try {
      Run(scaled, options, raw, reason, type);
    } catch (const DsdpCallFailed& f) {
      raw.status = SolveStatus::kNumericalError;
      if (raw.phase.empty()) raw.phase = "error";
      raw.detail = f.call + " returned error code " + std::to_string(f.code);
      raw.z.resize(0);
      raw.block_duals.clear();
    }
    const double p = raw.primal_objective / scaling.cost + data.objective_constant;
    const double d = raw.dual_objective / scaling.cost + data.objective_constant;
    if (raw.detail.empty()) {
      raw.status = internal::MapDsdpOutcome(reason, type, internal::RelativeGap(p, d),
                                            options.inaccurate_gap_tolerance);
    }
  }

  static void Run(const internal::SdpaProblemData& d, const SolverOptions& o,
                  internal::RawOutcome& raw, DsdpStopReason& reason_out,
                  DsdpSolutionType& type_out) {
    const int m = d.m;
    const int nb = static_cast<int>(d.blocks.size());
    Storage st;
    DSDP_C* raw_dsdp = nullptr;
    Check(DSDPCreate(m, &raw_dsdp), "DSDPCreate");
    std::unique_ptr<DSDP_C, DsdpDeleter> dsdp(raw_dsdp);

    // Block numbering inside DSDP's SDP cone (LP blocks are not part of it).
    std::vector<int> sdp_slot(nb, -1);
    int num_sdp = 0;
    int lp_block = -1;
    for (int b = 0; b < nb; ++b) {
      if (d.blocks[b].kind == internal::SdpaBlockKind::kSdp) {
        sdp_slot[b] = num_sdp++;
      } else {
        lp_block = b;
      }
    }
    SDPCone sdpcone = nullptr;
    if (num_sdp > 0) {
      Check(DSDPCreateSDPCone(dsdp.get(), num_sdp, &sdpcone), "DSDPCreateSDPCone");
      for (int b = 0; b < nb; ++b) {
        if (sdp_slot[b] < 0) continue;
        Check(SDPConeSetBlockSize(sdpcone, sdp_slot[b], d.blocks[b].size), "SDPConeSetBlockSize");
      }
    }
    for (int i = 1; i <= m; ++i) Check(DSDPSetDualObjective(dsdp.get(), i, -d.c[i - 1]), "DSDPSetDualObjective");

    // SDP data: per (variable i, block) the packed entries of −Fᵢ (i = 0 gives C = −F₀).
    for (int i = 0; i <= m; ++i) {
      std::vector<std::vector<std::pair<int, double>>> per_block(nb);
      for (const internal::SdpaEntry& e : d.F[i]) {
        if (sdp_slot[e.block] < 0) continue;
        // Our entries are upper (row ≤ col); DSDP's packed lower index of (col, row).
        per_block[e.block].emplace_back(e.col * (e.col + 1) / 2 + e.row, -e.value);
      }
      for (int b = 0; b < nb; ++b) {
        if (per_block[b].empty()) continue;
        std::sort(per_block[b].begin(), per_block[b].end());
        std::vector<int> idx;
        std::vector<double> val;
        for (const auto& [k, v] : per_block[b]) {
          idx.push_back(k);
          val.push_back(v);
        }
        st.sdp_index.push_back(std::move(idx));
        st.sdp_value.push_back(std::move(val));
        Check(SDPConeSetASparseVecMat(sdpcone, sdp_slot[b], i, d.blocks[b].size, 1.0, 0,
                                      st.sdp_index.back().data(), st.sdp_value.back().data(),
                                      static_cast<int>(st.sdp_value.back().size())),
              "SDPConeSetASparseVecMat");
      }
    }

    // LP rows: column-compressed over columns 0 (C) … m (Aₘ), rows sorted in each column.
    LPCone lpcone = nullptr;
    if (lp_block >= 0) {
      st.lp_begin.assign(m + 2, 0);
      for (int i = 0; i <= m; ++i) {
        std::vector<std::pair<int, double>> col;
        for (const internal::SdpaEntry& e : d.F[i])
          if (e.block == lp_block) col.emplace_back(e.row, -e.value);
        std::sort(col.begin(), col.end());
        for (const auto& [r, v] : col) {
          st.lp_row.push_back(r);
          st.lp_value.push_back(v);
        }
        st.lp_begin[i + 1] = static_cast<int>(st.lp_row.size());
      }
      Check(DSDPCreateLPCone(dsdp.get(), &lpcone), "DSDPCreateLPCone");
      Check(LPConeSetData(lpcone, d.blocks[lp_block].size, st.lp_begin.data(), st.lp_row.data(),
                          st.lp_value.data()),
            "LPConeSetData");
    }

    Check(DSDPSetMaxIts(dsdp.get(), o.max_iterations), "DSDPSetMaxIts");
    Check(DSDPSetGapTolerance(dsdp.get(), o.gap_tolerance), "DSDPSetGapTolerance");
    Check(DSDPSetStandardMonitor(dsdp.get(), o.verbose ? 1 : 0), "DSDPSetStandardMonitor");
    raw.phase = "setup";
    {
      // DSDPSetup printf()s "Trying Sparse M: …" unconditionally; keep stdout clean unless verbose.
      StdoutSilencer quiet(!o.verbose);
      Check(DSDPSetup(dsdp.get()), "DSDPSetup");
    }
    const auto t0 = std::chrono::steady_clock::now();
    raw.phase = "solve";
    Check(DSDPSolve(dsdp.get()), "DSDPSolve");
    raw.solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    Check(DSDPComputeX(dsdp.get()), "DSDPComputeX");

    DSDPTerminationReason reason = CONTINUE_ITERATING;
    DSDPSolutionType type = DSDP_PDUNKNOWN;
    Check(DSDPStopReason(dsdp.get(), &reason), "DSDPStopReason");
    Check(DSDPGetSolutionType(dsdp.get(), &type), "DSDPGetSolutionType");
    reason_out = static_cast<DsdpStopReason>(static_cast<int>(reason));
    type_out = static_cast<DsdpSolutionType>(static_cast<int>(type));
    raw.phase = std::string(internal::to_string(reason_out)) + "/" +
                std::string(internal::to_string(type_out));
    Check(DSDPGetIts(dsdp.get(), &raw.iterations), "DSDPGetIts");
    raw.iteration_limit_reached = raw.iterations >= o.max_iterations;
    double pp = 0.0, dd = 0.0;
    Check(DSDPGetPPObjective(dsdp.get(), &pp), "DSDPGetPPObjective");
    Check(DSDPGetDDObjective(dsdp.get(), &dd), "DSDPGetDDObjective");
    // DSDP maximises bᵀy = −cᵀz: our objective is −(D), our dual bound −(P).
    raw.primal_objective = -dd;
    raw.dual_objective = -pp;
    raw.z.resize(m);
    Check(DSDPGetY(dsdp.get(), raw.z.data(), m), "DSDPGetY");

    for (int b = 0; b < nb; ++b) {
      const int n = d.blocks[b].size;
      if (sdp_slot[b] >= 0) {
        double* X = nullptr;
        int len = 0;
        Check(SDPConeGetXArray(sdpcone, sdp_slot[b], &X, &len), "SDPConeGetXArray");
        if (len != n * (n + 1) / 2) throw DsdpCallFailed{"SDPConeGetXArray (unexpected length)", len};
        MatX Y(n, n);
        for (int r = 0; r < n; ++r)
          for (int c = 0; c <= r; ++c) Y(r, c) = Y(c, r) = X[r * (r + 1) / 2 + c];
        raw.block_duals.push_back(Y);
      } else {
        double* x = nullptr;
        int len = 0;
        Check(LPConeGetXArray(lpcone, &x, &len), "LPConeGetXArray");
        if (len != n) throw DsdpCallFailed{"LPConeGetXArray (unexpected length)", len};
        raw.block_duals.push_back(Eigen::Map<const MatX>(x, n, 1));
      }
    }
  }
};

}  // namespace

std::unique_ptr<SolverBackend> MakeDsdpBackend() { return std::make_unique<DsdpBackend>(); }

}  // namespace rcvs::sdp

// References
// [1] S. J. Benson, Y. Ye, "DSDP5 User Guide — Software for Semidefinite Programming",
//     ANL/MCS-TM-277, 2005, §2 (formulation), §4 (SDPCone data, packed format), §5 (LPCone).
