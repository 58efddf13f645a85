// A state bound shaped like those the synthesis produces, for the tests of the bounds computed on
// it (remainder_bound_test.cc, sampled_data_test.cc).
#pragma once

#include <vector>

#include "core/types.h"

namespace rcvs::funnel::testing {

/// n copies of scale·B, B long in attitude and correlated with the rate (positive definite).
inline std::vector<Mat6> FunnelLikeBound(int n, double scale) {
  Mat6 B = Mat6::Zero();
  B.topLeftCorner<3, 3>() = 0.5 * Mat3::Identity();
  B.bottomRightCorner<3, 3>() = 0.3 * Mat3::Identity();
  B.topRightCorner<3, 3>() = -0.2 * Mat3::Identity();
  B.bottomLeftCorner<3, 3>() = -0.2 * Mat3::Identity();
  return std::vector<Mat6>(n, scale * B);
}

}  // namespace rcvs::funnel::testing
