#include "core/json_io.h"

#include <cmath>

#include "core/error.h"
#include "core/io.h"

namespace rcvs {

namespace fs = std::filesystem;
using nlohmann::json;

json ReadJsonFile(const fs::path& path, const std::string& writer) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    throw InputError(path.string() + ": missing (written by `rcvs " + writer + "`; run it first)");
  }
  if (fs::is_directory(path, ec)) throw InputError(path.string() + ": is a directory, not a file");
  try {
    return json::parse(ReadFile(path, path.string()));
  } catch (const json::exception& e) {
    throw InputError(path.string() + ": not valid JSON (" + e.what() + ")");
  }
}

void RequireFormat(const json& j, const std::string& format, const std::string& source) {
  const json& tag = JsonMember(j, "format", source);
  if (!tag.is_string() || tag.get<std::string>() != format) {
    throw InputError(JsonFieldName(source, "format") + " is " + tag.dump() + ", expected \"" + format +
                     "\" (written by another version of rcvs: re-run the stage that writes it)");
  }
}

std::string JsonFieldName(const std::string& where, const std::string& key) {
  // A bare file name takes ": key"; a field path inside a file takes ".key".
  return where + (where.find(": ") == std::string::npos ? ": " : ".") + key;
}

const json& JsonMember(const json& o, const std::string& key, const std::string& where) {
  if (!o.is_object() || !o.contains(key)) throw InputError(JsonFieldName(where, key) + ": missing");
  return o[key];
}

double JsonNumber(const json& o, const std::string& key, const std::string& where) {
  const json& v = JsonMember(o, key, where);
  if (!v.is_number() || !std::isfinite(v.get<double>())) throw InputError(JsonFieldName(where, key) + ": not a number");
  return v.get<double>();
}

long JsonInteger(const json& o, const std::string& key, const std::string& where) {
  const json& v = JsonMember(o, key, where);
  if (!v.is_number_integer()) throw InputError(JsonFieldName(where, key) + ": not an integer");
  return v.get<long>();
}

bool JsonBool(const json& o, const std::string& key, const std::string& where) {
  const json& v = JsonMember(o, key, where);
  if (!v.is_boolean()) throw InputError(JsonFieldName(where, key) + ": not true/false");
  return v.get<bool>();
}

std::string JsonString(const json& o, const std::string& key, const std::string& where) {
  const json& v = JsonMember(o, key, where);
  if (!v.is_string()) throw InputError(JsonFieldName(where, key) + ": not a string");
  return v.get<std::string>();
}

const json& JsonObject(const json& o, const std::string& key, const std::string& where) {
  const json& v = JsonMember(o, key, where);
  if (!v.is_object()) throw InputError(JsonFieldName(where, key) + ": not an object");
  return v;
}

const json& JsonArray(const json& o, const std::string& key, const std::string& where) {
  const json& v = JsonMember(o, key, where);
  if (!v.is_array()) throw InputError(JsonFieldName(where, key) + ": not an array");
  return v;
}

std::vector<double> JsonNumbers(const json& o, const std::string& key, const std::string& where) {
  const json& a = JsonArray(o, key, where);
  std::vector<double> out;
  out.reserve(a.size());
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_number() || !std::isfinite(a[i].get<double>())) {
      throw InputError(JsonFieldName(where, key) + "[" + std::to_string(i) + "]: not a number");
    }
    out.push_back(a[i].get<double>());
  }
  return out;
}

MatX JsonMatrix(const json& o, const std::string& key, int rows, int cols, const std::string& where) {
  const json& j = JsonMember(o, key, where);
  const std::string what = JsonFieldName(where, key);
  if (!j.is_array() || static_cast<int>(j.size()) != rows) throw InputError(what + ": expected " + std::to_string(rows) + " rows");
  MatX m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    if (!j[i].is_array() || static_cast<int>(j[i].size()) != cols) {
      throw InputError(what + ": row " + std::to_string(i) + " must have " + std::to_string(cols) + " numbers");
    }
    for (int c = 0; c < cols; ++c) {
      if (!j[i][c].is_number() || !std::isfinite(j[i][c].get<double>())) {
        throw InputError(what + ": row " + std::to_string(i) + " entry " + std::to_string(c) + ": not a number");
      }
      m(i, c) = j[i][c].get<double>();
    }
  }
  return m;
}

}  // namespace rcvs
