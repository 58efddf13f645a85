// Shared pieces of the Python module rcvs._rcvs (docs/python.md): the registration function of
// each part, the Scenario wrapper every part takes, and the numpy argument checks that turn a
// wrong shape into rcvs.InputError with a one-line message naming the argument.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "core/scenario.h"
#include "core/types.h"

namespace rcvs::python {

namespace py = pybind11;

/// The Python object rcvs.Scenario: an immutable, validated scenario.
struct PyScenario {
  Scenario scenario;
};

/// A scenario argument: an rcvs.Scenario, a scenario file path (str or os.PathLike) or None
/// (the built-in default).  InputError for anything else.
Scenario ScenarioArg(const py::handle& obj);

void RegisterScenario(py::module_& m);
void RegisterStages(py::module_& m);
void RegisterFunnel(py::module_& m);
void RegisterPerception(py::module_& m);

/// JSON as the equivalent Python object (dict, list, float, int, str, bool, None).
py::object JsonToPython(const nlohmann::json& j);

/// A numpy shape as Python prints it: "(5,)", "(4, 3)".
std::string ShapeText(const py::array& a);

/// Times given as a number or a 1-D array.  `scalar` remembers which, so that results keep the
/// shape the caller used (a number in → no leading axis out).
struct Times {
  std::vector<double> t;  ///< [s]
  bool scalar = true;
};
/// InputError "<name>: ..." unless `obj` is a number or a 1-D array of finite numbers.
Times ToTimes(const py::handle& obj, const char* name);

/// Rows of a (cols,) or (N, cols) float array: `rows` vectors of `cols` numbers.  `scalar` says
/// the input had no leading axis.  InputError naming `name` and the expected shape otherwise.
struct Rows {
  std::vector<VecX> rows;
  bool scalar = true;
};
Rows ToRows(const py::handle& obj, int cols, const char* name);

/// The number of results when times and rows broadcast (a single time or a single row is
/// repeated); InputError naming both arguments when their lengths differ.
size_t Broadcast(const Times& t, const Rows& x, const char* t_name, const char* x_name);

/// A float64 array of shape `shape`, or without the leading axis when `scalar` (then shape[0] = 1).
py::array_t<double> NewArray(std::vector<py::ssize_t> shape, bool scalar);

}  // namespace rcvs::python
