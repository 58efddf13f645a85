#include "verify/verify_record.h"

#include "core/error.h"
#include "core/json_io.h"

namespace rcvs::verify {

using nlohmann::json;

VerifyRecord VerifyRecordFromJson(const json& j, const std::string& src) {
  VerifyRecord v;
  v.path = src;
  RequireFormat(j, "rcvs.verify/1", src);
  v.certified = JsonBool(j, "certified", src);
  v.passed = j.contains("passed") ? JsonBool(j, "passed", src) : v.certified;
  v.ranks = j.contains("ranks") ? static_cast<int>(JsonInteger(j, "ranks", src)) : 1;
  v.monte_carlo = JsonObject(j, "monte_carlo", src);
  for (const auto& [name, campaign] : v.monte_carlo.items()) {
    const std::string w = src + ": monte_carlo";
    const std::string wc = JsonFieldName(w, name);
    JsonObject(v.monte_carlo, name, w);
    JsonInteger(campaign, "runs", wc);
    JsonNumber(campaign, "fraction_in_funnel", wc);
    JsonNumber(campaign, "fraction_control_in_Rmax", wc);
  }
  if (j.contains("terminal_pointing")) {
    const json& tp = JsonObject(j, "terminal_pointing", src);
    const std::string w = src + ": terminal_pointing";
    v.terminal_pointing = TerminalPointingRecord{JsonNumber(tp, "certified_bound_deg", w), JsonNumber(tp, "first_order_deg", w)};
  }
  if (j.contains("dense_check")) v.dense_check = JsonObject(j, "dense_check", src);
  if (j.contains("gamma_check")) v.gamma_check = JsonObject(j, "gamma_check", src);
  return v;
}

VerifyRecord ReadVerifyRecord(const std::filesystem::path& path) {
  return VerifyRecordFromJson(ReadJsonFile(path, "verify"), path.string());
}

}  // namespace rcvs::verify
