// Flight-like use of the exported controller: no dependency beyond the C++ standard library.
//   gain_schedule_example RUN_DIR [t]
// loads RUN_DIR/gains.csv and RUN_DIR/nominal.csv and prints u(t, y) for a small deviation y,
// then the torque 0.1 s later, before the next camera frame (y predicted, not held).
#include <cstdio>
#include <exception>
#include <string>

#include "rcvs/gain_schedule.h"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: gain_schedule_example RUN_DIR [t]\n");
    return 2;
  }
  const std::string dir = argv[1];
  const double t = argc > 2 ? std::stod(argv[2]) : 10.0;
  try {
    const rcvs::GainSchedule g = rcvs::GainSchedule::Load(dir + "/gains.csv", dir + "/nominal.csv");
    const std::array<double, 6> y = {1e-3, -5e-4, 2e-4, 1e-4, 0.0, -2e-4};  // measured minus nominal
    const auto u = g.Control(t, y);
    const auto un = g.NominalTorque(t);
    std::printf("t = %.3f s  u_nom = [%.6f %.6f %.6f] N m  u = [%.6f %.6f %.6f] N m\n", t, un[0], un[1], un[2], u[0], u[1], u[2]);
    if (g.can_predict()) {
      // Between camera frames the certified law propagates the frame's y (docs/export.md).
      const double t1 = t + 0.1;
      const auto u1 = g.Control(t1, g.Predict(t, y, t1));
      std::printf("t = %.3f s  u (no new frame since t = %.3f s) = [%.6f %.6f %.6f] N m\n", t1, t, u1[0], u1[1], u1[2]);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gain_schedule_example: %s\n", e.what());
    return 1;
  }
  return 0;
}
