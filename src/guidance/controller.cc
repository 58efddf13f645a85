#include "guidance/controller.h"

#include "dynamics/mrp.h"

namespace rcvs::guidance {

TrackingLawOptions TrackingLawOptions::FromScenario(const Scenario& s) {
  return {s.controller.K_Nm, s.controller.P_Nms, s.constraints.u_max_Nm};
}

TrackingLaw::TrackingLaw(const Mat3& inertia, const TrackingLawOptions& opt) : J_(inertia), opt_(opt) {}

Vec3 TrackingLaw::UnclippedTorque(const Vec3& sigma_BN, const Vec3& w, const ReferenceState& ref) const {
  const Mat3 dcm_BN = dynamics::MrpToDcm(sigma_BN);
  const Mat3 dcm_BR = dcm_BN * ref.dcm_RN.transpose();
  const Vec3 sigma_BR = dynamics::DcmToMrp(dcm_BR);
  const Vec3 omega_RN_B = dcm_BR * ref.omega_RN_R;
  const Vec3 omegaDot_RN_B = dcm_BR * ref.omegaDot_RN_R;  // the inertial (= R-frame) derivative, in B
  const Vec3 omega_BR_B = w - omega_RN_B;
  return -opt_.K * sigma_BR - opt_.P * omega_BR_B + J_ * (omegaDot_RN_B - w.cross(omega_RN_B)) + w.cross(J_ * w);
}

Vec3 TrackingLaw::Torque(const Vec3& sigma_BN, const Vec3& w, const ReferenceState& ref) const {
  return UnclippedTorque(sigma_BN, w, ref).cwiseMax(-opt_.u_max).cwiseMin(opt_.u_max);
}

}  // namespace rcvs::guidance
