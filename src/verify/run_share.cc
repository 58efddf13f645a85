#include "verify/internal/run_share.h"

#include <stdexcept>
#include <string>

#include "core/cluster.h"
#include "core/error.h"
#include "verify/internal/bytes.h"

namespace rcvs::verify::internal {

namespace {
void PutRun(std::string* s, const LoopRun& r) {
  PutBytes(s, r.index);
  PutMatrix(s, r.x);
  PutMatrix(s, r.u_held);
  PutBytes(s, r.keep);
  PutBytes(s, r.in_funnel);
  PutBytes(s, r.in_control);
  PutBytes(s, r.max_V);
  PutBytes(s, r.max_c);
  PutBytes(s, r.terminal_deg);
  PutBytes(s, r.max_torque);
  PutBytes(s, r.max_rate);
  PutBytes(s, r.max_off_boresight_deg);
  PutBytes(s, r.outside_fov_s);
  PutMatrix(s, r.max_rate_axis);
  PutBytes(s, r.max_fov);
  PutBytes(s, r.within_rate_limit);
  PutBytes(s, r.within_fov);
  PutString(s, r.why);
  PutBytes(s, r.kept.size());
  for (const auto& k : r.kept) {
    PutBytes(s, k.run);
    PutBytes(s, k.t);
    PutMatrix(s, k.eta);
    PutMatrix(s, k.u_B);
    PutBytes(s, k.V);
    PutMatrix(s, k.omega_BN_B);
    PutBytes(s, k.off_boresight_deg);
  }
}

LoopRun GetRun(ByteReader* in) {
  LoopRun r;
  r.index = in->Get<int>();
  in->GetMatrix(&r.x);
  in->GetMatrix(&r.u_held);
  r.keep = in->Get<bool>();
  r.in_funnel = in->Get<bool>();
  r.in_control = in->Get<bool>();
  r.max_V = in->Get<double>();
  r.max_c = in->Get<double>();
  r.terminal_deg = in->Get<double>();
  r.max_torque = in->Get<double>();
  r.max_rate = in->Get<double>();
  r.max_off_boresight_deg = in->Get<double>();
  r.outside_fov_s = in->Get<double>();
  in->GetMatrix(&r.max_rate_axis);
  r.max_fov = in->Get<double>();
  r.within_rate_limit = in->Get<bool>();
  r.within_fov = in->Get<bool>();
  r.why = in->GetString();
  r.kept.resize(in->Get<size_t>());
  for (auto& k : r.kept) {
    k.run = in->Get<int>();
    k.t = in->Get<double>();
    in->GetMatrix(&k.eta);
    in->GetMatrix(&k.u_B);
    k.V = in->Get<double>();
    in->GetMatrix(&k.omega_BN_B);
    k.off_boresight_deg = in->Get<double>();
  }
  return r;
}
}  // namespace

RunShare::RunShare(const MonteCarloOptions& opt) : job_(opt.job), runs_(opt.runs) {
  if (job_ != nullptr && job_->size() > 1) {
    rank_ = job_->rank();
    ranks_ = job_->size();
  }
}

int RunShare::count() const { return rank_ < runs_ ? (runs_ - rank_ + ranks_ - 1) / ranks_ : 0; }

int RunShare::run(int i) const { return rank_ + i * ranks_; }

void RunShare::Gather(std::vector<LoopRun>* runs) const {
  if (ranks_ == 1) return;
  std::string mine;
  for (int i = 0; i < count(); ++i) PutRun(&mine, (*runs)[static_cast<size_t>(run(i))]);
  const std::vector<std::string> all = job_->Gather(mine);
  for (size_t q = 1; q < all.size(); ++q) {
    ByteReader in(all[q], "verify: a gathered Monte Carlo record");
    while (!in.done()) {
      LoopRun r = GetRun(&in);
      if (r.index < 0 || r.index >= runs_ || r.index % ranks_ != static_cast<int>(q)) {
        throw RunError("verify: rank " + std::to_string(q) + " sent the record of run " + std::to_string(r.index) +
                       ", which is not one of its runs");
      }
      (*runs)[static_cast<size_t>(r.index)] = std::move(r);
    }
  }
}

}  // namespace rcvs::verify::internal
