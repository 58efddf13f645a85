#include "sweep/sweep_file.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "core/error.h"
#include "core/io.h"

namespace rcvs::sweep {

namespace fs = std::filesystem;

namespace {

std::string OneLineText(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  return s;
}

[[noreturn]] void Fail(const std::string& msg) { throw InputError(OneLineText(msg)); }

// A node as the TOML text WithOverrides takes ("30", "\"dsdp\"", "[1.0, 0.0, 0.0]").
// Numbers in their shortest round-trip form (toml++ prints 0.005 as 0.0050000000000000001), a
// float keeping a decimal point so that it stays a TOML float.
std::string NodeText(const toml::node& n) {
  if (const auto* f = n.as_floating_point()) {
    std::string t = FormatFull(f->get());
    if (t.find_first_of(".eEn") == std::string::npos) t += ".0";
    return t;
  }
  if (const auto* i = n.as_integer()) return std::to_string(i->get());
  if (const auto* str = n.as_string()) {  // a basic string (toml++ would print a 'literal' one)
    std::string t = "\"";
    for (char c : str->get()) {
      if (c == '"' || c == '\\') {
        t += '\\';
        t += c;
      } else if (static_cast<unsigned char>(c) < 0x20) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
        t += buf;
      } else {
        t += c;
      }
    }
    return t + "\"";
  }
  if (const auto* a = n.as_array()) {
    std::string t = "[";
    for (size_t k = 0; k < a->size(); ++k) t += (k ? ", " : "") + NodeText(*a->get(k));
    return t + "]";
  }
  std::ostringstream os;
  n.visit([&](const auto& v) { os << v; });
  return os.str();
}

bool Before(const toml::node& a, const toml::node& b) {
  const auto& pa = a.source().begin;
  const auto& pb = b.source().begin;
  return pa.line != pb.line ? pa.line < pb.line : pa.column < pb.column;
}

// The (dotted key, value) leaves of a table in file order: `camera.fov_deg = 30`,
// `"camera.fov_deg" = 30` and `[grid.camera] fov_deg = 30` all give "camera.fov_deg".
void Flatten(const toml::table& t, const std::string& prefix, std::vector<std::pair<std::string, const toml::node*>>* out) {
  std::vector<std::pair<std::string, const toml::node*>> items;
  for (const auto& [k, v] : t) items.emplace_back(std::string(k.str()), &v);
  std::sort(items.begin(), items.end(), [](const auto& a, const auto& b) { return Before(*a.second, *b.second); });
  for (const auto& [k, v] : items) {
    const std::string key = prefix.empty() ? k : prefix + "." + k;
    if (const auto* sub = v->as_table()) {
      Flatten(*sub, key, out);
    } else {
      out->emplace_back(key, v);
    }
  }
}

bool ValidName(const std::string& n) {
  if (n.empty() || n.size() > 120 || n[0] == '.') return false;
  return std::all_of(n.begin(), n.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-' || c == '+' || c == '=' ||
           c == ',';
  });
}

std::string Sanitize(std::string v) {
  if (v.size() >= 2 && v.front() == '"' && v.back() == '"') v = v.substr(1, v.size() - 2);
  for (char& c : v) {
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-' || c == '+';
    if (!ok) c = '_';
  }
  return v;
}

std::string Unquote(const std::string& v) {
  return v.size() >= 2 && v.front() == '"' && v.back() == '"' ? v.substr(1, v.size() - 2) : v;
}

}  // namespace

std::string FieldText(const Scenario& s, const std::string& dotted) {
  const auto dot = dotted.find('.');
  if (dot == std::string::npos) return "";
  const std::string section = dotted.substr(0, dot), key = dotted.substr(dot + 1);
  try {
    const toml::table t = toml::parse(SectionToToml(s, section));
    if (const auto* sec = t[section].as_table()) {
      if (const auto* n = sec->get(key)) return NodeText(*n);
    }
    if (const auto* n = t.get(key)) return NodeText(*n);
  } catch (const toml::parse_error&) {
  }
  return "";
}

std::string CaseValue(const SweepSpec& spec, const SweepCase& c, const std::string& field) {
  if (field == "scenario") {
    const std::string f = c.scenario_file.empty() ? spec.base_file : c.scenario_file;
    return f.empty() ? "default" : fs::path(f).stem().string();
  }
  return Unquote(FieldText(c.scenario, field));
}

SweepSpec ParseSweep(const std::string& text, const fs::path& file) {
  const std::string src = file.string();
  toml::table root;
  try {
    root = toml::parse(text, src);
  } catch (const toml::parse_error& e) {
    Fail(src + ":" + std::to_string(e.source().begin.line) + ":" + std::to_string(e.source().begin.column) + ": " +
         std::string(e.description()));
  }
  SweepSpec spec;
  spec.file = file;
  spec.title = file.filename().string();
  const fs::path dir = file.has_parent_path() ? file.parent_path() : fs::path(".");
  auto resolve = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (dir / p).lexically_normal().string(); };
  auto string_field = [&](const toml::node& n, const std::string& what) {
    if (!n.is_string()) Fail(src + ": " + what + ": expected a string, got " + NodeText(n));
    return std::string(*n.value<std::string>());
  };
  for (const auto& [k, v] : root) {
    const std::string key(k.str());
    if (key != "base" && key != "title" && key != "set" && key != "grid" && key != "case") {
      Fail(src + ": unknown key '" + key + "' (a sweep file has base, title, set, grid or case)");
    }
  }
  if (const auto* n = root.get("title")) spec.title = string_field(*n, "title");
  Scenario base = DefaultScenario();
  if (const auto* n = root.get("base")) {
    spec.base_file = resolve(string_field(*n, "base"));
    base = LoadScenario(spec.base_file);
  }
  if (const auto* n = root.get("set")) {
    if (!n->is_table()) Fail(src + ": set: expected a table of section.key = value");
    std::vector<std::pair<std::string, const toml::node*>> leaves;
    Flatten(*n->as_table(), "", &leaves);
    for (const auto& [key, v] : leaves) spec.common.emplace_back(key, NodeText(*v));
    base = WithOverrides(base, spec.common, src + ": set");
  }
  const toml::node* grid = root.get("grid");
  const toml::node* cases = root.get("case");
  if ((grid == nullptr) == (cases == nullptr)) {
    Fail(src + ": give either a [grid] of field = [values] or a list of [[case]] tables (" +
         (grid ? "both were given" : "neither was given") + ")");
  }
  std::set<std::string> names;
  auto add_case = [&](SweepCase c) {
    if (!ValidName(c.name)) {
      Fail(src + ": case '" + c.name + "': name: use letters, digits and . _ - + = , (at most 120, not starting with .)");
    }
    if (!names.insert(c.name).second) Fail(src + ": case '" + c.name + "': name: two cases have this name");
    const std::string where = src + ": case '" + c.name + "'";
    Scenario s = base;
    if (!c.scenario_file.empty()) {
      Scenario own;
      try {
        own = LoadScenario(c.scenario_file);
      } catch (const InputError& e) {
        Fail(where + ": scenario: " + e.what());
      }
      s = WithOverrides(own, spec.common, where + " set");
    }
    c.scenario = WithOverrides(s, c.overrides, where);
    if (auto err = c.scenario.Validate()) Fail(where + ": " + *err);
    spec.cases.push_back(std::move(c));
  };
  if (grid) {
    if (!grid->is_table() || grid->as_table()->empty()) Fail(src + ": grid: expected a table of section.key = [values]");
    std::vector<std::pair<std::string, const toml::node*>> leaves;
    Flatten(*grid->as_table(), "", &leaves);
    std::vector<std::vector<std::string>> values;
    for (const auto& [key, v] : leaves) {
      const auto* arr = v->as_array();
      if (!arr || arr->empty()) Fail(src + ": grid." + key + ": expected a non-empty array of values, got " + NodeText(*v));
      spec.varied.push_back(key);
      values.emplace_back();
      for (const auto& x : *arr) values.back().push_back(NodeText(x));
    }
    // Short names ("fov_deg=30") unless two varied fields share a key.
    std::map<std::string, int> key_count;
    for (const auto& f : spec.varied) ++key_count[f.substr(f.find('.') + 1)];
    size_t total = 1;
    for (const auto& v : values) total *= v.size();
    if (total > 100000) Fail(src + ": grid: " + std::to_string(total) + " cases (at most 100000)");
    for (size_t i = 0; i < total; ++i) {
      SweepCase c;
      size_t rest = i;
      std::vector<size_t> pick(values.size());
      for (size_t f = values.size(); f-- > 0;) {  // the first field varies slowest
        pick[f] = rest % values[f].size();
        rest /= values[f].size();
      }
      for (size_t f = 0; f < values.size(); ++f) {
        const std::string& field = spec.varied[f];
        const std::string key = field.substr(field.find('.') + 1);
        c.overrides.emplace_back(field, values[f][pick[f]]);
        c.name += (f ? "," : "") + (key_count[key] > 1 ? field : key) + "=" + Sanitize(values[f][pick[f]]);
      }
      add_case(std::move(c));
    }
  } else {
    const auto* arr = cases->as_array();
    if (!arr || arr->empty() || !arr->is_array_of_tables()) Fail(src + ": case: expected [[case]] tables");
    bool any_file = false;
    std::vector<std::string> fields;
    int index = 0;
    for (const auto& node : *arr) {
      ++index;
      const auto& t = *node.as_table();
      SweepCase c;
      char def[32];
      std::snprintf(def, sizeof def, "case-%03d", index);
      c.name = def;
      if (const auto* n = t.get("name")) c.name = string_field(*n, "case " + std::to_string(index) + ": name");
      if (const auto* n = t.get("scenario")) {
        c.scenario_file = resolve(string_field(*n, "case '" + c.name + "': scenario"));
        any_file = true;
      }
      toml::table rest = t;
      rest.erase("name");
      rest.erase("scenario");
      std::vector<std::pair<std::string, const toml::node*>> leaves;
      Flatten(rest, "", &leaves);
      for (const auto& [key, v] : leaves) {
        c.overrides.emplace_back(key, NodeText(*v));
        if (std::find(fields.begin(), fields.end(), key) == fields.end()) fields.push_back(key);
      }
      add_case(std::move(c));
    }
    if (any_file) spec.varied.push_back("scenario");
    spec.varied.insert(spec.varied.end(), fields.begin(), fields.end());
  }
  return spec;
}

SweepSpec LoadSweep(const fs::path& file) {
  std::error_code ec;
  if (fs::is_directory(file, ec)) Fail("--sweep: '" + file.string() + "' is a directory, not a sweep file");
  std::ifstream in(file, std::ios::binary);
  if (!in) Fail("--sweep: cannot open sweep file '" + file.string() + "' (no such file or not readable)");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParseSweep(ss.str(), file);
}

}  // namespace rcvs::sweep
