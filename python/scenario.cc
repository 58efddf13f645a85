// rcvs.Scenario: the scenario of docs/scenario.md from Python.  Every way of making one — the
// default, a file, TOML text, overrides — goes through the library's parser, so Python sees the
// CLI's validation and messages.  Field values are read from the scenario's own TOML form
// (ScenarioToToml), so the names and units are those of docs/scenario.md.
#include <sstream>

#include <pybind11/stl.h>
#include <toml++/toml.h>

#include "bindings.h"
#include "core/error.h"
#include "core/io.h"

namespace rcvs::python {

namespace {

py::object TomlToPython(const toml::node& n) {
  if (const auto* t = n.as_table()) {
    py::dict d;
    for (const auto& [k, v] : *t) d[py::str(std::string(k.str()))] = TomlToPython(v);
    return d;
  }
  if (const auto* a = n.as_array()) {
    py::list l;
    for (const auto& v : *a) l.append(TomlToPython(v));
    return l;
  }
  if (const auto* v = n.as_floating_point()) return py::float_(v->get());
  if (const auto* v = n.as_integer()) return py::int_(v->get());
  if (const auto* v = n.as_boolean()) return py::bool_(v->get());
  if (const auto* v = n.as_string()) return py::str(v->get());
  throw RunError("scenario: unexpected TOML value type in ScenarioToToml's output");
}

// {section: {key: value}} of the scenario's TOML (the text `rcvs scenario --check` prints), in file order (toml::table iterates its keys sorted): the order of
// the "key = value" lines of ScenarioToToml, which writes one per field.
py::dict ToDict(const Scenario& s) {
  const std::string text = ScenarioToToml(s, false);
  const toml::table t = toml::parse(text);
  py::dict out;
  std::istringstream lines(text);
  std::string line, section;
  while (std::getline(lines, line)) {
    if (line.size() > 2 && line.front() == '[') {
      section = line.substr(1, line.find(']') - 1);
      out[py::str(section)] = py::dict();
    } else if (const auto eq = line.find(" = "); eq != std::string::npos && !section.empty()) {
      const std::string key = line.substr(0, eq);
      out[py::str(section)][py::str(key)] = TomlToPython(*t.get(section)->as_table()->get(key));
    }
  }
  return out;
}

// A Python value as TOML value text for WithOverrides: bool, int, float, str, or a (nested)
// sequence of them (vectors, the inertia matrix); numpy scalars and arrays via tolist().
std::string ToTomlValue(const py::handle& v, const std::string& field) {
  if (py::hasattr(v, "tolist") && !py::isinstance<py::str>(v)) return ToTomlValue(v.attr("tolist")(), field);
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(v)) return std::string(py::str(v));
  if (py::isinstance<py::float_>(v)) {
    // repr is the shortest text that reads back to the same double; inf/nan reach the parser,
    // which names the field.
    return std::string(py::repr(v));
  }
  if (py::isinstance<py::str>(v)) {
    std::ostringstream os;
    os << toml::value<std::string>(v.cast<std::string>());  // quoted and escaped as TOML
    return os.str();
  }
  if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
    std::string out = "[";
    bool first = true;
    for (const auto& e : v) {
      out += (first ? "" : ", ") + ToTomlValue(e, field);
      first = false;
    }
    return out + "]";
  }
  throw InputError(field + ": cannot be set from a Python " + std::string(py::str(v.get_type().attr("__name__"))) +
                   " (give a bool, int, float, str or a list of them)");
}

PyScenario WithOverrides(const PyScenario& s, const py::dict& overrides) {
  std::vector<std::pair<std::string, std::string>> o;
  for (const auto& [k, v] : overrides) {
    if (!py::isinstance<py::str>(k)) {
      throw InputError("override: keys name one field as \"section.key\", got " + std::string(py::repr(k)));
    }
    const std::string field = k.cast<std::string>();
    o.emplace_back(field, ToTomlValue(v, "override: " + field));
  }
  return {WithOverrides(s.scenario, o, "override")};
}

// "section" → the section as a dict; "section.key" → the value.
py::object Get(const PyScenario& s, const std::string& dotted) {
  const py::dict all = ToDict(s.scenario);
  const auto dot = dotted.find('.');
  const py::str section(dotted.substr(0, dot));
  if (!all.contains(section)) {
    std::string known;
    for (const auto& name : ScenarioSections()) known += (known.empty() ? "" : ", ") + name;
    throw InputError("scenario: no section '" + std::string(section) + "' (sections: " + known + ")");
  }
  const py::dict sec = all[section];
  if (dot == std::string::npos) return sec;
  const py::str key(dotted.substr(dot + 1));
  if (!sec.contains(key)) throw InputError("scenario: no field '" + dotted + "' (docs/scenario.md lists the fields)");
  return sec[key];
}

}  // namespace

Scenario ScenarioArg(const py::handle& obj) {
  if (obj.is_none()) return DefaultScenario();
  if (py::isinstance<PyScenario>(obj)) return obj.cast<const PyScenario&>().scenario;
  if (py::isinstance<py::str>(obj) || py::hasattr(obj, "__fspath__")) {
    return LoadScenario(py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>());
  }
  throw InputError("scenario: expected an rcvs.Scenario, a scenario file path or None, got " +
                   std::string(py::str(obj.get_type().attr("__name__"))));
}

void RegisterScenario(py::module_& m) {
  py::class_<PyScenario>(m, "Scenario", R"(A validated, immutable RCVS scenario (docs/scenario.md).

Make one with Scenario.default(), Scenario.load(path), Scenario.from_toml(text) or
s.with_overrides({"camera.fov_deg": 30}); every one is checked as the CLI checks a scenario
file (rcvs.InputError naming the field).  Read fields as s["camera.fov_deg"], s.camera.fov_deg
or s["camera"] (a dict of the section); s.to_toml() gives the file form.)")
      .def(py::init([] { return PyScenario{DefaultScenario()}; }), "The built-in default scenario.")
      .def_static("default", [] { return PyScenario{DefaultScenario()}; }, "The built-in default scenario.")
      .def_static("load", [](const std::string& path) { return PyScenario{LoadScenario(path)}; }, py::arg("path"),
                  "Reads a scenario file (TOML; fields it does not set take the defaults).  rcvs.InputError for a "
                  "missing file or a bad field, with the CLI's message.")
      .def_static(
          "from_toml", [](const std::string& text, const std::string& source) { return PyScenario{ParseScenario(text, source)}; },
          py::arg("text"), py::arg("source") = "scenario",
          "Parses TOML text; `source` names it in error messages (\"<source>:<line>:<col>: field: problem\").")
      .def("with_overrides", &WithOverrides, py::arg("overrides"),
           "A copy with fields replaced: {\"section.key\": value} with value a bool, int, float, str or list "
           "(vectors, the inertia).  Validated as a file would be (rcvs.InputError naming the field).")
      .def(
          "to_toml", [](const PyScenario& s, bool comments) { return ScenarioToToml(s.scenario, comments); },
          py::arg("comments") = false,
          "The scenario as TOML (parses back to an identical scenario); comments=True adds each field's meaning, "
          "unit and range as `rcvs scenario` prints them.")
      .def("to_dict", [](const PyScenario& s) { return ToDict(s.scenario); },
           "Every field as {section: {key: value}}.")
      .def(
          "validate",
          [](const PyScenario& s) {
            if (auto err = s.scenario.Validate()) throw InputError(*err);
          },
          "Re-runs the cross-field checks (a Scenario is validated when made; this raises rcvs.InputError if not).")
      .def_static("sections", &ScenarioSections, "The section names, in file order.")
      .def("__getitem__", &Get, py::arg("field"), "s[\"section.key\"] → the value; s[\"section\"] → the section as a dict.")
      .def(
          "__getattr__",
          [](const PyScenario& s, const std::string& name) -> py::object {
            for (const auto& sec : ScenarioSections()) {
              if (sec == name) {
                // A namespace, so that s.camera.fov_deg reads like the TOML.
                return py::module_::import("types").attr("SimpleNamespace")(**Get(s, name).cast<py::dict>());
              }
            }
            throw py::attribute_error("Scenario has no section or attribute '" + name + "'");
          },
          py::arg("section"), "s.section → the section's fields as attributes (read-only copy).")
      .def("__eq__", [](const PyScenario& a, const PyScenario& b) {
        return ScenarioToToml(a.scenario, false) == ScenarioToToml(b.scenario, false);
      })
      .def("__repr__",
           [](const PyScenario& s) {
             return "<rcvs.Scenario: " + std::to_string(s.scenario.horizon.nodes) + " nodes over " +
                    FormatFull(s.scenario.horizon.duration_s) + " s, camera " +
                    std::to_string(s.scenario.camera.width_px) + "x" + std::to_string(s.scenario.camera.height_px) + ">";
           })
      .def(py::pickle([](const PyScenario& s) { return ScenarioToToml(s.scenario, false); },
                      [](const std::string& text) { return PyScenario{ParseScenario(text, "pickle")}; }));
}

}  // namespace rcvs::python
