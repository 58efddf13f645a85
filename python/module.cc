// rcvs._rcvs: the Python module's entry point (docs/python.md).  The library's InputError and
// RunError become rcvs.InputError (a ValueError) and rcvs.RunError (a RuntimeError) with the same
// one-line message the CLI prints after "rcvs: error: " / "rcvs: failed: "; logging starts as the
// CLI's does (info on stderr) and set_quiet() silences it and the progress bars.
#include <cmath>

#include <pybind11/pybind11.h>

#include "bindings.h"
#include "core/error.h"
#include "core/log.h"

namespace rcvs::python {

py::object JsonToPython(const nlohmann::json& j) {
  // The json module parses exactly what nlohmann writes; one conversion path for every artifact.
  // (Looked up per call: a static py::object would be released after the interpreter is gone.)
  return py::module_::import("json").attr("loads")(j.dump());
}

std::string ShapeText(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

namespace {

py::array_t<double, py::array::c_style | py::array::forcecast> AsFloatArray(const py::handle& obj, const char* name) {
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);  // null when not numeric
  if (!a) {
    throw InputError(std::string(name) + ": expected numbers, got " +
                     std::string(py::str(obj.get_type().attr("__name__"))));
  }
  return a;
}
}  // namespace

Times ToTimes(const py::handle& obj, const char* name) {
  auto a = AsFloatArray(obj, name);
  if (a.ndim() > 1) {
    throw InputError(std::string(name) + ": expected a number or a 1-D array of times [s], got shape " + ShapeText(a));
  }
  Times out;
  out.scalar = a.ndim() == 0;
  out.t.assign(a.data(), a.data() + a.size());
  for (double t : out.t) {
    if (!std::isfinite(t)) throw InputError(std::string(name) + ": times must be finite, got " + std::to_string(t));
  }
  return out;
}

Rows ToRows(const py::handle& obj, int cols, const char* name) {
  auto a = AsFloatArray(obj, name);
  const std::string want = "(" + std::to_string(cols) + ",) or (N, " + std::to_string(cols) + ")";
  if (!((a.ndim() == 1 && a.shape(0) == cols) || (a.ndim() == 2 && a.shape(1) == cols))) {
    throw InputError(std::string(name) + ": expected shape " + want + ", got shape " + ShapeText(a));
  }
  Rows out;
  out.scalar = a.ndim() == 1;
  const py::ssize_t n = out.scalar ? 1 : a.shape(0);
  for (py::ssize_t i = 0; i < n; ++i) out.rows.push_back(Eigen::Map<const VecX>(a.data() + i * cols, cols));
  return out;
}

size_t Broadcast(const Times& t, const Rows& x, const char* t_name, const char* x_name) {
  const size_t nt = t.t.size(), nx = x.rows.size();
  if (!t.scalar && !x.scalar && nt != nx) {
    throw InputError(std::string(x_name) + ": has " + std::to_string(nx) + " rows but " + t_name + " has " +
                     std::to_string(nt) + " times (give one row per time, or a single row)");
  }
  if (t.scalar && x.scalar) return 1;
  return t.scalar ? nx : nt;
}

py::array_t<double> NewArray(std::vector<py::ssize_t> shape, bool scalar) {
  if (scalar) shape.erase(shape.begin());
  return py::array_t<double>(shape);
}

}  // namespace rcvs::python

PYBIND11_MODULE(_rcvs, m) {
  namespace py = pybind11;
  using namespace rcvs::python;
  m.doc() =
      "RCVS from Python: scenarios, the pipeline stages, the funnel certificate, the exported controller and "
      "perception (docs/python.md).  Errors are rcvs.InputError (bad input: a field, a file, an array shape; the "
      "CLI's exit status 2) and rcvs.RunError (a failed run; exit status 1), with the CLI's one-line messages.";
  py::register_exception<rcvs::InputError>(m, "InputError", PyExc_ValueError)
      .doc() = "Bad input: a scenario field, a missing or malformed file, a wrong array shape (the CLI's exit status 2).";
  py::register_exception<rcvs::RunError>(m, "RunError", PyExc_RuntimeError)
      .doc() = "The run failed: an I/O failure or a stage that could not complete (the CLI's exit status 1).";
  rcvs::InitLogging(false);
  m.def(
      "set_quiet", [](bool quiet) { rcvs::InitLogging(quiet); }, py::arg("quiet") = true,
      "Silence (True) or restore (False) the log on stderr and the progress bars, for every later call, as the "
      "CLI's --quiet does.  A stage function's quiet= argument overrides it for that call; the stages' printed "
      "summaries go to the C stdout unless quiet.");
  m.def("quiet", &rcvs::LoggingQuiet, "Whether set_quiet(True) is in effect.");
  RegisterScenario(m);
  RegisterStages(m);
  RegisterFunnel(m);
  RegisterPerception(m);
}
