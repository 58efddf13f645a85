// Cameras the tests of several stages share.
#pragma once

#include "core/scenario.h"

namespace rcvs::testing {

/// A camera a user would try: wider than high (28° by 19.6° half-angles before distortion),
/// barrel distortion, the principal point off centre.
inline CameraConfig WideBarrelCamera() {
  CameraConfig c;
  c.width_px = 192;
  c.height_px = 128;
  c.fx_px = c.fy_px = 180.0;
  c.cx_px = 97.0;
  c.cy_px = 62.0;
  c.k1 = -0.12;
  c.k2 = 0.02;
  return c;
}

}  // namespace rcvs::testing
