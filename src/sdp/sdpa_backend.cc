// SDPA 7.3 backend.  The ONLY file that includes sdpa_call.h: it pulls in `using namespace
// std;` and bare macros (rError, rMessage, TimeStart, …), so it stays inside this TU.
//
// SDPA's primal is exactly our standard form (sdpa_format.h): min cᵀz s.t. Σ Fᵢzᵢ − F₀ ⪰ 0.
// Its rError() prints and calls exit(), so SdpaProblemData::Validate() runs before any input
// call (Drake had to do the same for CSDP).
#include <sdpa_call.h>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <mutex>
#include <streambuf>
#include <string>

#include "core/error.h"
#include "sdp/internal/sdpa_format.h"
#include "sdp/internal/solve_common.h"
#include "sdp/internal/status_mapping.h"
#include "sdp/solver.h"

namespace rcvs::sdp {
namespace {

using internal::SdpaPhase;

// The mirror enum in status_mapping.h must keep SDPA's numbering.
static_assert(static_cast<int>(SDPA::noINFO) == static_cast<int>(SdpaPhase::kNoInfo));
static_assert(static_cast<int>(SDPA::pFEAS) == static_cast<int>(SdpaPhase::kPFeas));
static_assert(static_cast<int>(SDPA::dFEAS) == static_cast<int>(SdpaPhase::kDFeas));
static_assert(static_cast<int>(SDPA::pdFEAS) == static_cast<int>(SdpaPhase::kPdFeas));
static_assert(static_cast<int>(SDPA::pdINF) == static_cast<int>(SdpaPhase::kPdInf));
static_assert(static_cast<int>(SDPA::pFEAS_dINF) == static_cast<int>(SdpaPhase::kPFeasDInf));
static_assert(static_cast<int>(SDPA::pINF_dFEAS) == static_cast<int>(SdpaPhase::kPInfDFeas));
static_assert(static_cast<int>(SDPA::pdOPT) == static_cast<int>(SdpaPhase::kPdOpt));
static_assert(static_cast<int>(SDPA::pUNBD) == static_cast<int>(SdpaPhase::kPUnbd));
static_assert(static_cast<int>(SDPA::dUNBD) == static_cast<int>(SdpaPhase::kDUnbd));

// The phase in SDPA's manual naming (see status_mapping.h: getPhaseValue() is in SDPA's
// internal, primal-dual-reversed naming; getPhaseString() is not).  The value is used as a
// cross-check and, should the string ever be unreadable, as the fallback.
SdpaPhase ManualPhase(SDPA& sdpa) {
  char buf[64] = {0};
  sdpa.getPhaseString(buf);
  const SdpaPhase from_string = internal::PhaseFromSdpaString(buf);
  const SdpaPhase from_value =
      internal::SwapPrimalDual(static_cast<SdpaPhase>(static_cast<int>(sdpa.getPhaseValue())));
  return from_string == SdpaPhase::kNoInfo ? from_value : from_string;
}

// SDPA writes diagnostics ("pINF_dFEAS criteria :: line 1211 …", "Strange behavior : primal <
// dual") to std::cout whatever setDisplay says.  Unless verbose, std::cout is pointed at a
// null buffer while SDPA runs (reference-counted, so concurrent solves are fine; output that
// other threads send to std::cout meanwhile is dropped — rcvs logs through spdlog, not cout).
class NullBuffer : public std::streambuf {
 protected:
  int overflow(int c) override { return traits_type::not_eof(c); }
};

class ScopedCoutSilencer {
 public:
  explicit ScopedCoutSilencer(bool active) : active_(active) {
    if (!active_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    if (depth_++ == 0) saved_ = std::cout.rdbuf(&null_);
  }
  ~ScopedCoutSilencer() {
    if (!active_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    if (--depth_ == 0) std::cout.rdbuf(saved_);
  }
  ScopedCoutSilencer(const ScopedCoutSilencer&) = delete;
  ScopedCoutSilencer& operator=(const ScopedCoutSilencer&) = delete;

 private:
  bool active_;
  static inline std::mutex mutex_;
  static inline int depth_ = 0;
  static inline std::streambuf* saved_ = nullptr;
  static inline NullBuffer null_;
};

// SDPA 7.3 is not reentrant: two SDPA objects solving in different threads crash (measured:
// 4 threads × 20 solves of a 6×6 log-det problem segfault).  Every SDPA object lives and dies
// under this lock, so concurrent Solve calls are safe but run one after the other.
std::mutex& SdpaMutex() {
  static std::mutex m;
  return m;
}

void Configure(SDPA& sdpa, const SolverOptions& o) {
  sdpa.setParameterType(SDPA::PARAMETER_DEFAULT);
  sdpa.setParameterMaxIteration(o.max_iterations);
  sdpa.setParameterEpsilonStar(o.gap_tolerance);
  sdpa.setParameterEpsilonDash(o.feasibility_tolerance);
  sdpa.setParameterLowerBound(o.objective_lower_bound);
  sdpa.setParameterUpperBound(o.objective_upper_bound);
  sdpa.setNumThreads(o.threads);
  sdpa.setDisplay(o.verbose ? stdout : nullptr);
  sdpa.setResultFile(nullptr);
}

struct SdpaRun {
  SdpaPhase phase = SdpaPhase::kNoInfo;
  double seconds = 0.0;
};

// SDPA reports some internal failures (e.g. a failed Cholesky factorisation in a degenerate
// problem) by printing to stdout — silenced here — and calling exit(0), which would end rcvs with
// status 0 and no artifact.  While a solve runs, an atexit handler turns such an exit into a clear
// message and status 1.
std::atomic<bool> g_in_sdpa_solve{false};
// Set in a child process of SolveInChild: there an exit inside SDPA ends only the child, with
// this status, and the parent reports it.
std::atomic<bool> g_in_child_solve{false};
constexpr int kChildSdpaExited = 3;
constexpr int kChildFailed = 4;

void ExitDuringSdpaSolve() {
  if (g_in_child_solve.load()) ::_exit(kChildSdpaExited);
  if (!g_in_sdpa_solve.load()) return;
  static const char msg[] =
      "rcvs: failed: the SDPA library ended the process inside a solve (SDPA exits on internal numerical errors); "
      "try synthesis.solver = \"dsdp\", or lower synthesis.multiplier_max\n";
  [[maybe_unused]] const auto n = ::write(2, msg, sizeof(msg) - 1);
  ::_exit(1);
}

void RegisterExitHandlerOnce() {
  static std::once_flag once;
  std::call_once(once, [] { std::atexit(ExitDuringSdpaSolve); });
}

struct SdpaExitGuard {
  SdpaExitGuard() {
    RegisterExitHandlerOnce();
    g_in_sdpa_solve.store(true);
  }
  ~SdpaExitGuard() { g_in_sdpa_solve.store(false); }
};

// `in_child`: SolveInChild's process, which has one thread and its own stdout (no lock taken:
// another thread of the parent may have held it when the process was forked).
SdpaRun RunSdpa(SDPA& sdpa, const SolverOptions& o, bool in_child = false) {
  ScopedCoutSilencer silence(!o.verbose && !in_child);
  const SdpaExitGuard guard;
  const auto t0 = std::chrono::steady_clock::now();
  sdpa.initializeSolve();
  sdpa.solve();
  SdpaRun run;
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  run.phase = ManualPhase(sdpa);
  return run;
}

class SdpaBackend final : public internal::ScaledBackend {
 public:
  std::string name() const override { return "sdpa"; }

 private:
  void SolveScaled(const internal::SdpaProblemData& scaled, const internal::SdpaProblemData& data,
                   const internal::Scaling& scaling, const SolverOptions& options,
                   internal::RawOutcome& raw) const override {
    if (options.own_process && SolveInChild(scaled, data, scaling, options, raw)) return;
    std::lock_guard<std::mutex> lock(SdpaMutex());
    Run(scaled, data, scaling, options, raw, /*in_child=*/false);
  }

  // One SDPA solve in this process; the caller holds SdpaMutex or is SolveInChild's child.
  static void Run(const internal::SdpaProblemData& scaled, const internal::SdpaProblemData& data,
                  const internal::Scaling& scaling, const SolverOptions& options, internal::RawOutcome& raw,
                  bool in_child) {
    internal::SetBlasThreads(options.blas_threads);

    auto sdpa = std::make_unique<SDPA>();
    Configure(*sdpa, options);
    const int m = scaled.m;
    const int nb = static_cast<int>(scaled.blocks.size());
    sdpa->inputConstraintNumber(m);
    sdpa->inputBlockNumber(nb);
    for (int b = 0; b < nb; ++b) {
      const bool lp = scaled.blocks[b].kind == internal::SdpaBlockKind::kLp;
      sdpa->inputBlockSize(b + 1, lp ? -scaled.blocks[b].size : scaled.blocks[b].size);
      sdpa->inputBlockType(b + 1, lp ? SDPA::LP : SDPA::SDP);
    }
    sdpa->initializeUpperTriangleSpace();
    for (int i = 0; i < m; ++i) sdpa->inputCVec(i + 1, scaled.c[i]);
    for (int i = 0; i <= m; ++i) {
      for (const internal::SdpaEntry& e : scaled.F[i]) {
        sdpa->inputElement(i, e.block + 1, e.row + 1, e.col + 1, e.value);
      }
    }
    sdpa->initializeUpperTriangle();
    const SdpaRun run = RunSdpa(*sdpa, options, in_child);

    raw.phase = std::string(internal::to_string(run.phase));
    raw.iterations = sdpa->getIteration();
    raw.solve_time_s = run.seconds;
    raw.iteration_limit_reached = raw.iterations >= options.max_iterations;
    raw.primal_objective = sdpa->getPrimalObj();
    raw.dual_objective = sdpa->getDualObj();
    const double* xvec = sdpa->getResultXVec();
    raw.z = Eigen::Map<const VecX>(xvec, m);
    for (int b = 0; b < nb; ++b) {
      const int n = scaled.blocks[b].size;
      const double* Y = sdpa->getResultYMat(b + 1);
      if (scaled.blocks[b].kind == internal::SdpaBlockKind::kLp) {
        raw.block_duals.push_back(Eigen::Map<const MatX>(Y, n, 1));
      } else {
        raw.block_duals.push_back(Eigen::Map<const MatX>(Y, n, n));  // column-major n×n
      }
    }
    const double p = raw.primal_objective / scaling.cost + data.objective_constant;
    const double d = raw.dual_objective / scaling.cost + data.objective_constant;
    raw.status = internal::MapSdpaPhase(run.phase, internal::RelativeGap(p, d),
                                        raw.iteration_limit_reached, options.inaccurate_gap_tolerance);
    sdpa->terminate();
    sdpa.reset();
  }

  // SolverOptions::own_process: the solve in a forked child, its outcome sent back through a
  // pipe.  False when no child could be started (the caller then solves in this process).
  static bool SolveInChild(const internal::SdpaProblemData& scaled, const internal::SdpaProblemData& data,
                           const internal::Scaling& scaling, const SolverOptions& options, internal::RawOutcome& raw) {
    RegisterExitHandlerOnce();  // before the fork: the child must not take call_once's lock
    // Under the lock, so that no SDPA solve of this process is half-way through SDPA's global
    // state when the child copies it, and so that no other solve's child inherits this pipe's
    // write end (the parent's copy is closed before the lock is released).
    int fds[2];
    pid_t pid = -1;
    {
      std::lock_guard<std::mutex> lock(SdpaMutex());
      if (::pipe(fds) != 0) return false;
      pid = ::fork();
      if (pid > 0) ::close(fds[1]);
      if (pid < 0) {
        ::close(fds[0]);
        ::close(fds[1]);
      }
    }
    if (pid < 0) return false;
    if (pid == 0) {
      // The child: one thread, a copy of the parent's memory.  It never returns: _exit skips the
      // parent's atexit handlers and stdio buffers (which would be flushed twice otherwise).
      ::close(fds[0]);
      g_in_child_solve.store(true);
      if (!options.verbose) {
        const int devnull = ::open("/dev/null", O_WRONLY);
        if (devnull >= 0) ::dup2(devnull, STDOUT_FILENO);
      }
      try {
        internal::RawOutcome out;
        Run(scaled, data, scaling, options, out, /*in_child=*/true);
        const std::string bytes = EncodeOutcome(out);
        ::_exit(WriteAll(fds[1], bytes) ? 0 : kChildFailed);
      } catch (...) {
        ::_exit(kChildFailed);
      }
    }
    // Read until the message is whole (its length comes first), so that the end of file is
    // needed only when the child fails.
    std::string bytes;
    char buf[1 << 16];
    for (;;) {
      if (bytes.size() >= sizeof(std::uint64_t)) {
        std::uint64_t length = 0;
        std::memcpy(&length, bytes.data(), sizeof length);
        if (bytes.size() >= length) break;
      }
      const ssize_t n = ::read(fds[0], buf, sizeof buf);
      if (n > 0) {
        bytes.append(buf, static_cast<size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        break;
      }
    }
    ::close(fds[0]);
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    const bool exited_ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (exited_ok && DecodeOutcome(bytes, &raw)) return true;
    raw = internal::RawOutcome{};
    raw.status = SolveStatus::kNumericalError;
    raw.phase = "child process";
    if (WIFEXITED(status) && WEXITSTATUS(status) == kChildSdpaExited) {
      raw.detail = "the SDPA library ended its process inside the solve (SDPA exits on internal numerical errors)";
    } else if (WIFSIGNALED(status)) {
      raw.detail = std::string("the solve's process was killed by signal ") + std::to_string(WTERMSIG(status)) + " (" +
                   ::strsignal(WTERMSIG(status)) + ")";
    } else {
      raw.detail = "the solve's process ended with status " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                   " and no outcome";
    }
    return true;
  }

  static bool WriteAll(int fd, const std::string& bytes) {
    size_t off = 0;
    while (off < bytes.size()) {
      const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return false;
      off += static_cast<size_t>(n);
    }
    return true;
  }

  // The outcome as bytes, its total length first (the same machine reads them: native layout,
  // doubles bit for bit).
  static std::string EncodeOutcome(const internal::RawOutcome& r) {
    std::string b(sizeof(std::uint64_t), '\0');
    auto put = [&b](const void* p, size_t n) { b.append(static_cast<const char*>(p), n); };
    auto put_i = [&](long long v) { put(&v, sizeof v); };
    auto put_d = [&](double v) { put(&v, sizeof v); };
    auto put_s = [&](const std::string& s) {
      put_i(static_cast<long long>(s.size()));
      put(s.data(), s.size());
    };
    auto put_m = [&](const auto& m) {
      put_i(m.rows());
      put_i(m.cols());
      put(m.data(), sizeof(double) * static_cast<size_t>(m.size()));
    };
    put_i(static_cast<long long>(r.status));
    put_s(r.phase);
    put_s(r.detail);
    put_m(r.z);
    put_i(static_cast<long long>(r.block_duals.size()));
    for (const MatX& m : r.block_duals) put_m(m);
    put_d(r.primal_objective);
    put_d(r.dual_objective);
    put_i(r.iterations);
    put_d(r.solve_time_s);
    put_i(r.iteration_limit_reached ? 1 : 0);
    const std::uint64_t length = b.size();
    std::memcpy(b.data(), &length, sizeof length);
    return b;
  }

  static bool DecodeOutcome(const std::string& b, internal::RawOutcome* out) {
    size_t off = sizeof(std::uint64_t);
    std::uint64_t length = 0;
    if (b.size() < off) return false;
    std::memcpy(&length, b.data(), sizeof length);
    if (length != b.size()) return false;
    bool ok = true;
    auto get = [&](void* p, size_t n) {
      if (!ok || b.size() - off < n) {
        ok = false;
        return;
      }
      std::memcpy(p, b.data() + off, n);
      off += n;
    };
    auto get_i = [&] {
      long long v = 0;
      get(&v, sizeof v);
      return v;
    };
    auto get_d = [&] {
      double v = 0;
      get(&v, sizeof v);
      return v;
    };
    auto get_s = [&] {
      const long long n = get_i();
      std::string s;
      if (!ok || n < 0 || static_cast<size_t>(n) > b.size() - off) {
        ok = false;
        return s;
      }
      s.assign(b.data() + off, static_cast<size_t>(n));
      off += static_cast<size_t>(n);
      return s;
    };
    auto get_m = [&] {
      const long long rows = get_i(), cols = get_i();
      MatX m;
      if (!ok || rows < 0 || cols < 0 || (rows > 0 && static_cast<size_t>(cols) > (b.size() - off) / 8 / static_cast<size_t>(rows))) {
        ok = false;
        return m;
      }
      m.resize(rows, cols);
      get(m.data(), sizeof(double) * static_cast<size_t>(m.size()));
      return m;
    };
    internal::RawOutcome r;
    r.status = static_cast<SolveStatus>(get_i());
    r.phase = get_s();
    r.detail = get_s();
    const MatX z = get_m();
    if (ok && z.cols() != 1 && z.size() != 0) return false;
    if (ok) r.z = Eigen::Map<const VecX>(z.data(), z.size());
    const long long nb = get_i();
    if (!ok || nb < 0 || static_cast<size_t>(nb) > b.size()) return false;
    for (long long i = 0; i < nb && ok; ++i) r.block_duals.push_back(get_m());
    r.primal_objective = get_d();
    r.dual_objective = get_d();
    r.iterations = static_cast<int>(get_i());
    r.solve_time_s = get_d();
    r.iteration_limit_reached = get_i() != 0;
    if (!ok || off != b.size()) return false;
    *out = std::move(r);
    return true;
  }
};

}  // namespace

std::unique_ptr<SolverBackend> MakeSdpaBackend() { return std::make_unique<SdpaBackend>(); }

SolveResult SolveSdpaFile(const std::string& path, const SolverOptions& options) {
  internal::RequireValid(options);
  // Our parser first: SDPA's reader calls exit() on malformed input.
  const internal::SdpaProblemData data = internal::ReadSdpaFile(path);
  SolveResult r;
  r.backend = "sdpa";
  if (auto why = data.Validate()) {
    throw InputError("SolveSdpaFile: " + path + ": " + *why + ".");
  }
  std::lock_guard<std::mutex> lock(SdpaMutex());
  internal::SetBlasThreads(options.blas_threads);
  auto sdpa = std::make_unique<SDPA>();
  Configure(*sdpa, options);
  {
    ScopedCoutSilencer silence(!options.verbose);
    // SDPA's reader echoes the file's comment lines to this FILE* without a null check.
    std::FILE* echo = options.verbose ? stdout : std::fopen("/dev/null", "w");
    if (echo == nullptr) echo = std::tmpfile();
    if (echo == nullptr) throw RunError("SolveSdpaFile: cannot open a sink for SDPA's reader.");
    std::string name = path;  // SDPA's API takes a mutable char*
    sdpa->readInput(name.data(), echo, SDPA::SPARSE);
    if (echo != stdout) std::fclose(echo);
  }
  const SdpaRun run = RunSdpa(*sdpa, options);
  r.backend_phase = std::string(internal::to_string(run.phase));
  r.iterations = sdpa->getIteration();
  r.solve_time_s = run.seconds;
  r.primal_objective = sdpa->getPrimalObj();
  r.dual_objective = sdpa->getDualObj();
  r.gap = internal::RelativeGap(r.primal_objective, r.dual_objective);
  r.x = Eigen::Map<const VecX>(sdpa->getResultXVec(), sdpa->getConstraintNumber());
  r.status = internal::MapSdpaPhase(run.phase, r.gap,
                                    r.iterations >= options.max_iterations,
                                    options.inaccurate_gap_tolerance);
  r.message = "SDPA on '" + path + "' ended with phase " + r.backend_phase + " after " +
              std::to_string(r.iterations) + " iterations (status " +
              std::string(to_string(r.status)) + ").";
  sdpa->terminate();
  return r;
}

}  // namespace rcvs::sdp
