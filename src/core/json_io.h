// Typed field access for the JSON artifacts of a run directory (docs/funnel.md § Reading the
// artifacts).  Every reader of an artifact goes through these, so that a malformed file is one
// InputError line naming the file and the field — "runs/x/funnel.json: nodes[5].Y: missing" —
// and the CLI exits with status 2, never a JSON library exception.
//
// `where` is the file ("runs/x/funnel.json") or the file and a field path inside it
// ("runs/x/funnel.json: nodes[5]"); a member `key` of it is named "<file>: <key>" or
// "<file>: nodes[5].<key>".
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/types.h"

namespace rcvs {

/// The JSON file at `path`: InputError "<path>: missing (written by `rcvs <writer>`; run it first)"
/// when absent, "<path>: not valid JSON (...)" when it does not parse (a truncated file).
nlohmann::json ReadJsonFile(const std::filesystem::path& path, const std::string& writer);

/// The format tag of an artifact ("rcvs.verify/1"): InputError "<source>: format: missing" or
/// "<source>: format is \"rcvs.verify/2\", expected \"rcvs.verify/1\"" for another version.
void RequireFormat(const nlohmann::json& j, const std::string& format, const std::string& source);

/// The name of member `key` of `where` (see the file comment).
std::string JsonFieldName(const std::string& where, const std::string& key);

/// o[key]; InputError "<where>.<key>: missing" when `o` is not an object or has no `key`.
const nlohmann::json& JsonMember(const nlohmann::json& o, const std::string& key, const std::string& where);
/// o[key] as a finite number ("not a number" otherwise).
double JsonNumber(const nlohmann::json& o, const std::string& key, const std::string& where);
/// o[key] as an integer ("not an integer" otherwise).
long JsonInteger(const nlohmann::json& o, const std::string& key, const std::string& where);
/// o[key] as a boolean ("not true/false" otherwise).
bool JsonBool(const nlohmann::json& o, const std::string& key, const std::string& where);
/// o[key] as a string ("not a string" otherwise).
std::string JsonString(const nlohmann::json& o, const std::string& key, const std::string& where);
/// o[key] as an object / an array ("not an object" / "not an array" otherwise).
const nlohmann::json& JsonObject(const nlohmann::json& o, const std::string& key, const std::string& where);
const nlohmann::json& JsonArray(const nlohmann::json& o, const std::string& key, const std::string& where);
/// o[key] as an array of finite numbers ("<where>.<key>[3]: not a number" otherwise).
std::vector<double> JsonNumbers(const nlohmann::json& o, const std::string& key, const std::string& where);
/// o[key] as a rows × cols matrix of finite numbers, an array of rows ("expected 6 rows", "row 2
/// must have 6 numbers", "row 2 entry 4: not a number" otherwise).
MatX JsonMatrix(const nlohmann::json& o, const std::string& key, int rows, int cols, const std::string& where);

}  // namespace rcvs
