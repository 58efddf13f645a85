// Perception from Python (docs/perception.md, docs/rendering.md): rcvs.render (the camera
// simulator at a time and attitude, the relative position from the passive HCW orbit as the
// dataset and vision-in-the-loop place the camera), rcvs.PoseNet (the pose CNN) and
// rcvs.PerceptionMap (image + gyro → x̂, the composed map of perception_map.h).  Images are
// uint8 arrays (H, W, 3), RGB, row v = image row, as render::Image stores them.
#include <cmath>
#include <memory>

#include <pybind11/stl.h>

#include "bindings.h"
#include "core/error.h"
#include "core/io.h"
#include "dynamics/truth.h"
#include "guidance/nominal.h"
#include "perception/perception_map.h"
#include "perception/pose_net.h"
#include "render/renderer.h"

namespace rcvs::python {

namespace {

// (H, W, 3) or (N, H, W, 3) uint8 → images; InputError naming the expected shape otherwise.
std::vector<render::Image> ToImages(const py::object& obj, int width, int height, bool* scalar) {
  const std::string want = "(N, " + std::to_string(height) + ", " + std::to_string(width) + ", 3) or (" +
                           std::to_string(height) + ", " + std::to_string(width) + ", 3)";
  if (!py::isinstance<py::array>(obj)) throw InputError("images: expected a numpy uint8 array of shape " + want);
  const py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!(a.dtype().kind() == 'u' && a.dtype().itemsize() == 1)) {
    throw InputError("images: expected dtype uint8 (8-bit RGB), got " + std::string(py::str(a.dtype())));
  }
  const bool one = a.ndim() == 3;
  const py::ssize_t off = one ? 0 : 1;
  if (!((a.ndim() == 3 || a.ndim() == 4) && a.shape(off) == height && a.shape(off + 1) == width && a.shape(off + 2) == 3)) {
    throw InputError("images: expected shape " + want + ", got " + ShapeText(a));
  }
  *scalar = one;
  const auto c = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
  const size_t n = one ? 1 : static_cast<size_t>(a.shape(0)), px = static_cast<size_t>(width) * height * 3;
  std::vector<render::Image> out(n);
  for (size_t i = 0; i < n; ++i) {
    out[i].width = width;
    out[i].height = height;
    out[i].data.assign(c.data() + i * px, c.data() + (i + 1) * px);
  }
  return out;
}

py::array_t<std::uint8_t> FromImages(const std::vector<render::Image>& images, bool scalar) {
  const auto& f = images.front();
  std::vector<py::ssize_t> shape = {static_cast<py::ssize_t>(images.size()), f.height, f.width, 3};
  if (scalar) shape.erase(shape.begin());
  py::array_t<std::uint8_t> out(shape);
  std::uint8_t* p = out.mutable_data();
  for (const auto& im : images) p = std::copy(im.data.begin(), im.data.end(), p);
  return out;
}

perception::PoseNet LoadNet(const std::string& path, const Scenario& s) {
  return perception::PoseNet::Load(path, s.camera.width_px, s.camera.height_px);
}

py::array_t<std::uint8_t> Render(const py::object& scenario, const py::object& t_obj, const py::object& state_obj,
                                 std::uint64_t noise_seed, int threads) {
  const Scenario s = ScenarioArg(scenario);
  const Times t = ToTimes(t_obj, "t");
  if (threads < 1 || threads > 256) throw InputError("threads: " + std::to_string(threads) + " is not in 1..256");
  std::vector<Vec3> sigma_BN(t.t.size());
  bool scalar = t.scalar;
  if (state_obj.is_none()) {
    // The nominal attitude at t, as `rcvs render` draws it.
    const double T = s.horizon.duration_s;
    for (double ti : t.t) {
      if (ti < 0.0 || ti > T) {
        throw InputError("t: " + FormatFull(ti) + " s is outside the nominal trajectory [0, " + FormatFull(T) +
                         "] s (give state= to render elsewhere)");
      }
    }
    py::gil_scoped_release release;
    const guidance::NominalInterpolator nominal(guidance::SimulateNominal(s), s.ego.inertia_kg_m2);
    for (size_t i = 0; i < t.t.size(); ++i) sigma_BN[i] = nominal.State(t.t[i]).head<3>();
  } else {
    const Rows x = ToRows(state_obj, 6, "state");
    const size_t n = Broadcast(t, x, "t", "state");
    scalar = t.scalar && x.scalar;
    sigma_BN.resize(n);
    for (size_t i = 0; i < n; ++i) sigma_BN[i] = (x.scalar ? x.rows[0] : x.rows[i]).head<3>();
  }
  const size_t n = sigma_BN.size();
  std::vector<render::Image> images(n);
  {
    py::gil_scoped_release release;
    const render::RenderOptions opt = render::RenderOptions::FromScenario(s, threads);
    if (auto err = opt.Validate()) throw InputError("render: " + *err);
    const render::Renderer renderer(s, opt);
    const dynamics::HcwPassiveOrbit orbit = dynamics::MakeHcwOrbit(s);
    for (size_t i = 0; i < n; ++i) {
      render::RenderPose pose;
      pose.t = t.scalar ? t.t[0] : t.t[i];
      pose.sigma_BN = sigma_BN[i];
      pose.r_BT_H = orbit.Position(pose.t);
      pose.noise_seed = noise_seed;
      images[i] = renderer.Render(pose);
    }
  }
  return FromImages(images, scalar);
}

py::dict PosesToDict(const std::vector<perception::RelativePose>& poses, bool scalar) {
  py::array_t<double> r = NewArray({static_cast<py::ssize_t>(poses.size()), 3}, scalar);
  py::array_t<double> dcm = NewArray({static_cast<py::ssize_t>(poses.size()), 3, 3}, scalar);
  double* pr = r.mutable_data();
  double* pd = dcm.mutable_data();
  for (const auto& p : poses) {
    for (int i = 0; i < 3; ++i) *pr++ = p.r_TB_C[i];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) *pd++ = p.dcm_CT(i, j);
  }
  py::dict d;
  d["r_TB_C"] = r;
  d["dcm_CT"] = dcm;
  return d;
}

using NetPtr = std::shared_ptr<perception::PoseNet>;
using MapPtr = std::shared_ptr<perception::PerceptionMap>;

}  // namespace

void RegisterPerception(py::module_& m) {
  m.def("render", &Render, py::arg("scenario"), py::arg("t"), py::arg("state") = py::none(), py::arg("noise_seed") = 0,
        py::arg("threads") = 1,
        R"(Camera images of the target (docs/rendering.md): uint8 RGB (H, W, 3), or (N, H, W, 3) for N times
and/or N states.

The ego is at the passive HCW relative position r_BT_H(t) of the scenario and looks along +x_B
from the attitude σ_BN of `state` = [σ_BN; ω_BN_B] (6 or (N, 6)), or of the nominal trajectory
at t when state=None (then t must lie in [0, horizon.duration_s]).  The [render] section sets
the sun, samples per pixel and sensor (noise on or off); noise_seed=0 uses seeds.base.)");

  py::class_<perception::PoseNet, NetPtr>(m, "PoseNet", R"(The pose CNN (docs/perception.md): one image → the target's pose relative to the camera,
r_TB_C [m] (camera-frame components) and dcm_CT (target → camera components).)")
      .def_static(
          "load", [](const std::string& path, const py::object& scenario) { return std::make_shared<perception::PoseNet>(LoadNet(path, ScenarioArg(scenario))); },
          py::arg("path"), py::arg("scenario") = py::none(),
          "Reads a model file (model.rcvsnet); the scenario's camera size must be the model's (scenario=None: the "
          "default scenario).  rcvs.InputError naming the file otherwise.")
      .def_property_readonly("width_px", &perception::PoseNet::image_width_px, "Image width the model takes [px].")
      .def_property_readonly("height_px", &perception::PoseNet::image_height_px, "Image height the model takes [px].")
      .def(
          "predict",
          [](const perception::PoseNet& net, const py::object& images_obj) {
            bool scalar = true;
            const std::vector<render::Image> images = ToImages(images_obj, net.image_width_px(), net.image_height_px(), &scalar);
            std::vector<perception::RelativePose> poses;
            {
              py::gil_scoped_release release;
              std::vector<const render::Image*> ptrs;
              for (const auto& im : images) ptrs.push_back(&im);
              poses = net.Predict(ptrs);
            }
            return PosesToDict(poses, scalar);
          },
          py::arg("images"),
          "{\"r_TB_C\": (N, 3) [m], \"dcm_CT\": (N, 3, 3)} for uint8 images (N, H, W, 3); without the leading axis "
          "for one image (H, W, 3).");

  py::class_<perception::PerceptionMap, MapPtr>(m, "PerceptionMap", R"(The composed perception map (docs/perception.md § Composed map): image + gyro → x̂ =
[σ̂_BN; ω̂_BN_B].  The CNN's relative pose and the known target geometry at t give σ̂_BN by TRIAD;
ω̂ is the gyro's measurement, passed through.  y = x̂ − x̄(t) is what the controller uses.)")
      .def_static(
          "load",
          [](const std::string& path, const py::object& scenario) {
            const Scenario s = ScenarioArg(scenario);
            return std::make_shared<perception::PerceptionMap>(s, LoadNet(path, s));
          },
          py::arg("path"), py::arg("scenario") = py::none(), "The map with the CNN of the model file `path`.")
      .def(
          "measure",
          [](const perception::PerceptionMap& map, const py::object& images_obj, const py::object& t_obj,
             const py::object& omega_obj, const py::object& sigma_ref_obj) {
            bool scalar = true;
            const auto& net = map.net();
            const std::vector<render::Image> images = ToImages(images_obj, net.image_width_px(), net.image_height_px(), &scalar);
            const Times t = ToTimes(t_obj, "t");
            const Rows omega = ToRows(omega_obj, 3, "omega_meas_B");
            const Rows ref = sigma_ref_obj.is_none() ? Rows{{Vec3::Zero()}, true} : ToRows(sigma_ref_obj, 3, "sigma_ref");
            const size_t n = images.size();
            auto pick = [n](const auto& v, bool one, const char* name) {
              if (!one && v.size() != n) {
                throw InputError(std::string(name) + ": has " + std::to_string(v.size()) + " entries for " +
                                 std::to_string(n) + " images");
              }
            };
            pick(t.t, t.scalar, "t");
            pick(omega.rows, omega.scalar, "omega_meas_B");
            pick(ref.rows, ref.scalar, "sigma_ref");
            std::vector<const render::Image*> ptrs;
            std::vector<double> ts;
            std::vector<Vec3> om, sr;
            for (size_t i = 0; i < n; ++i) {
              ptrs.push_back(&images[i]);
              ts.push_back(t.scalar ? t.t[0] : t.t[i]);
              om.push_back(omega.scalar ? omega.rows[0] : omega.rows[i]);
              sr.push_back(ref.scalar ? ref.rows[0] : ref.rows[i]);
            }
            std::vector<Vec6> x;
            {
              py::gil_scoped_release release;
              x = map.MeasureBatch(ptrs, ts, om, sr);
            }
            py::array_t<double> out = NewArray({static_cast<py::ssize_t>(n), 6}, scalar);
            double* p = out.mutable_data();
            for (const auto& xi : x) p = std::copy(xi.data(), xi.data() + 6, p);
            return out;
          },
          py::arg("images"), py::arg("t"), py::arg("omega_meas_B"), py::arg("sigma_ref") = py::none(),
          "x̂ = [σ̂_BN; ω̂_BN_B] (6, or (N, 6)) for images taken at times t [s] with gyro readings omega_meas_B "
          "[rad/s] (3 or (N, 3)); σ̂ in the MRP set nearest sigma_ref (default 0: the short set; pass σ̄_BN(t) "
          "near the switching surface).");

  m.def(
      "gyro_measurement",
      [](const PyScenario& s, const py::object& omega_obj, std::uint64_t seed, std::uint64_t counter) {
        const Rows omega = ToRows(omega_obj, 3, "omega_BN_B");
        if (!omega.scalar) throw InputError("omega_BN_B: give one rate (3,)");
        const Vec3 w = perception::GyroMeasurement(s.scenario.gyro, omega.rows[0], seed, counter);
        py::array_t<double> out(3);
        std::copy(w.data(), w.data() + 3, out.mutable_data());
        return out;
      },
      py::arg("scenario"), py::arg("omega_BN_B"), py::arg("seed"), py::arg("counter"),
      "The modelled rate gyro's ω̂ = ω + b + n [rad/s] ([gyro]: bias b fixed per seed, noise n new per counter).");
}

}  // namespace rcvs::python
