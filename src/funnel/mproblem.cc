#include "funnel/mproblem.h"

#include <cmath>
#include <limits>

#include "core/log.h"
#include "core/parallel.h"
#include "core/interp.h"

namespace rcvs::funnel {

double InnerGamma(const MatX& E_pinv, const VecX& g, const VecX& a) {
  const double pn = (E_pinv * g).norm();
  const double an = a.norm();
  if (pn == 0.0) return 0.0;
  if (an == 0.0) return std::numeric_limits<double>::infinity();
  return pn / an;
}

MatX InnerMinimizer(const MatX& E_pinv, const VecX& g, const VecX& a) {
  const VecX p = E_pinv * g;
  return p * a.transpose() / a.squaredNorm();
}

MProblemResult SolveMProblem(const FunnelProblem& prob, const std::vector<Mat6>& bound, const MProblemOptions& opt) {
  Stopwatch clock;
  const int m = prob.num_nodes() - 1;
  const MatX& E = prob.E();
  const MatX E_pinv = E.transpose() * (E * E.transpose()).inverse();
  const MatX& F = prob.F();
  MProblemResult res;
  res.gamma.assign(m, 0.0);
  res.worst_t.assign(m, 0.0);
  res.worst_eta.assign(m, Vec6::Zero());

  auto work = [&](int j) {
    // One stream per interval: results do not depend on the number of threads.
    std::mt19937_64 rng(opt.seed * 1000003ull + static_cast<std::uint64_t>(j));
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const double t0 = prob.nodes()[j].t, t1 = prob.nodes()[j + 1].t;
    const int n_boundary = static_cast<int>(std::lround(opt.boundary_fraction * opt.samples_per_interval));
    for (int i = 0; i < opt.samples_per_interval; ++i) {
      const double sg = u01(rng);
      const double t = t0 + sg * (t1 - t0);
      const Mat6 Q = FirstOrderHold(bound[j], bound[j + 1], sg);
      const Mat6 L = Eigen::LLT<Mat6>(Q).matrixL();
      const Vec6 eta = L * SampleUnitBall6(rng, i < n_boundary);
      const Vec6 g = prob.Remainder(eta, t);
      const double gam = InnerGamma(E_pinv, g, F * eta);
      if (gam > res.gamma[j]) {
        res.gamma[j] = gam;
        res.worst_t[j] = t;
        res.worst_eta[j] = eta;
      }
    }
  };
  ParallelFor(m, opt.threads, work);  // a worker's exception is rethrown here, after the join
  res.samples = static_cast<long>(m) * opt.samples_per_interval;
  res.seconds = clock.Seconds();
  return res;
}

}  // namespace rcvs::funnel
