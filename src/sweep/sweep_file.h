// The sweep file (docs/sweep.md): a base scenario and either a grid of field values (the
// Cartesian product) or a list of cases, each case a set of scenario overrides with a name.
// Every case is resolved and validated when the file is read, so a bad case stops the sweep
// before anything runs, with one line naming the case and the field.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "core/scenario.h"

namespace rcvs::sweep {

/// ("section.key", TOML value text), as WithOverrides (core/scenario.h) takes them.
using Override = std::pair<std::string, std::string>;

struct SweepCase {
  std::string name;                ///< directory name under DIR/cases/ (letters, digits, . _ - + = ,)
  std::string scenario_file;       ///< the case's own base scenario file; empty: the sweep's base
  std::vector<Override> overrides;  ///< the case's own overrides, applied after the sweep's [set]
  Scenario scenario;               ///< resolved and validated
};

struct SweepSpec {
  std::filesystem::path file;      ///< the sweep file
  std::string title;               ///< optional; the file name when absent
  std::string base_file;           ///< base scenario file (resolved path); empty: the built-in default
  std::vector<Override> common;    ///< [set]: overrides applied to every case
  /// The varied fields, in file order: the grid's fields, or every field some case overrides
  /// ("scenario" first when some case names its own scenario file).
  std::vector<std::string> varied;
  std::vector<SweepCase> cases;
};

/// Parses sweep-file text; relative scenario paths are taken from `file`'s directory.
/// InputError, one line "<file>: case '<name>' (<field>): problem" or "<file>: <key>: problem".
SweepSpec ParseSweep(const std::string& toml_text, const std::filesystem::path& file);
/// Reads and parses a sweep file (InputError when it cannot be read).
SweepSpec LoadSweep(const std::filesystem::path& file);

/// The value of field "section.key" of `s` as TOML text (what ScenarioToToml writes).
std::string FieldText(const Scenario& s, const std::string& dotted);
/// The value a case has for a varied field: its scenario file's name for "scenario", else the
/// field's TOML text with the quotes of a string removed.
std::string CaseValue(const SweepSpec& spec, const SweepCase& c, const std::string& field);

}  // namespace rcvs::sweep
