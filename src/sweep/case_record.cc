#include "sweep/case_record.h"

#include "core/error.h"
#include "core/io.h"
#include "core/json_io.h"

namespace rcvs::sweep {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json ToJson(const Percentiles& p) { return {{"median", p.median}, {"p95", p.p95}, {"max", p.max}}; }

Percentiles PercentilesFromJson(const json& o, const std::string& key, const std::string& where) {
  JsonObject(o, key, where);
  const std::string w = JsonFieldName(where, key);
  return {JsonNumber(o[key], "median", w), JsonNumber(o[key], "p95", w), JsonNumber(o[key], "max", w)};
}

std::optional<double> OptionalNumber(const json& o, const std::string& key, const std::string& where) {
  if (!o.contains(key)) return std::nullopt;
  return JsonNumber(o, key, where);
}

std::optional<std::string> OptionalString(const json& o, const std::string& key, const std::string& where) {
  if (!o.contains(key)) return std::nullopt;
  return JsonString(o, key, where);
}

int Int(const json& o, const std::string& key, const std::string& where) {
  return static_cast<int>(JsonInteger(o, key, where));
}

}  // namespace

bool CampaignHeadline::operator==(const CampaignHeadline& o) const {
  const auto same = [](const std::optional<Percentiles>& a, const std::optional<Percentiles>& b) {
    return a.has_value() == b.has_value() && (!a || (a->median == b->median && a->p95 == b->p95 && a->max == b->max));
  };
  return runs == o.runs && fraction_in_funnel == o.fraction_in_funnel &&
         fraction_control_in_Rmax == o.fraction_control_in_Rmax && max_torque_Nm == o.max_torque_Nm &&
         certified_law == o.certified_law && same(terminal_pointing_error_deg, o.terminal_pointing_error_deg);
}

bool CaseRecord::operator==(const CaseRecord& o) const {
  return name == o.name && scenario_hash == o.scenario_hash && values == o.values && passed == o.passed &&
         failed_stage == o.failed_stage && reason == o.reason && certified == o.certified &&
         entry_volume == o.entry_volume && kappa == o.kappa && mu == o.mu &&
         entry_volume_ratio_to_uniform == o.entry_volume_ratio_to_uniform && error_model == o.error_model &&
         monte_carlo == o.monte_carlo && terminal_pointing_error_max_deg == o.terminal_pointing_error_max_deg &&
         peak_torque_Nm == o.peak_torque_Nm && headline_error == o.headline_error && stages == o.stages &&
         rank == o.rank && threads == o.threads && wall_time_s == o.wall_time_s;
}

json ToJson(const CaseRecord& r) {
  json j = {{"format", kCaseFormat},
            {"name", r.name},
            {"scenario_hash", r.scenario_hash},
            {"values", json::object()},
            {"status", r.passed ? "passed" : "failed"},
            {"failed_stage", r.failed_stage},
            {"reason", r.reason},
            {"certified", r.certified},
            {"stages", json::array()},
            {"rank", r.rank},
            {"threads", r.threads},
            {"wall_time_s", r.wall_time_s}};
  for (const auto& [field, value] : r.values) j["values"][field] = value;
  const auto put = [&j](const char* key, const std::optional<double>& v) {
    if (v) j[key] = *v;
  };
  put("entry_volume", r.entry_volume);
  put("kappa", r.kappa);
  put("mu", r.mu);
  put("entry_volume_ratio_to_uniform", r.entry_volume_ratio_to_uniform);
  put("terminal_pointing_error_max_deg", r.terminal_pointing_error_max_deg);
  put("peak_torque_Nm", r.peak_torque_Nm);
  if (r.error_model) j["error_model"] = *r.error_model;
  if (r.headline_error) j["headline_error"] = *r.headline_error;
  if (r.monte_carlo) {
    json campaigns = json::object();
    for (const auto& [name, c] : *r.monte_carlo) {
      json cj = {{"runs", c.runs},
                 {"fraction_in_funnel", c.fraction_in_funnel},
                 {"fraction_control_in_Rmax", c.fraction_control_in_Rmax},
                 {"max_torque_Nm", c.max_torque_Nm},
                 {"certified_law", c.certified_law}};
      if (c.terminal_pointing_error_deg) cj["terminal_pointing_error_deg"] = ToJson(*c.terminal_pointing_error_deg);
      campaigns[name] = cj;
    }
    j["monte_carlo"] = campaigns;
  }
  for (const StageRecord& s : r.stages) {
    j["stages"].push_back({{"stage", s.stage}, {"source", s.source}, {"status", s.status}, {"seconds", s.seconds}});
  }
  return j;
}

CaseRecord CaseRecordFromJson(const json& j, const std::string& src) {
  CaseRecord r;
  RequireFormat(j, kCaseFormat, src);
  r.name = JsonString(j, "name", src);
  r.scenario_hash = JsonString(j, "scenario_hash", src);
  const json& values = JsonObject(j, "values", src);
  for (const auto& [field, value] : values.items()) r.values[field] = JsonString(values, field, src + ": values");
  const std::string status = JsonString(j, "status", src);
  if (status != "passed" && status != "failed") {
    throw InputError(JsonFieldName(src, "status") + ": '" + status + "' is neither \"passed\" nor \"failed\"");
  }
  r.passed = status == "passed";
  r.failed_stage = JsonString(j, "failed_stage", src);
  r.reason = JsonString(j, "reason", src);
  r.certified = JsonBool(j, "certified", src);
  r.entry_volume = OptionalNumber(j, "entry_volume", src);
  r.kappa = OptionalNumber(j, "kappa", src);
  r.mu = OptionalNumber(j, "mu", src);
  r.entry_volume_ratio_to_uniform = OptionalNumber(j, "entry_volume_ratio_to_uniform", src);
  r.terminal_pointing_error_max_deg = OptionalNumber(j, "terminal_pointing_error_max_deg", src);
  r.peak_torque_Nm = OptionalNumber(j, "peak_torque_Nm", src);
  r.error_model = OptionalString(j, "error_model", src);
  r.headline_error = OptionalString(j, "headline_error", src);
  if (j.contains("monte_carlo")) {
    const json& mc = JsonObject(j, "monte_carlo", src);
    r.monte_carlo.emplace();
    for (const auto& [name, cj] : mc.items()) {
      const std::string w = JsonFieldName(src + ": monte_carlo", name);
      JsonObject(mc, name, src + ": monte_carlo");
      CampaignHeadline c;
      c.runs = Int(cj, "runs", w);
      c.fraction_in_funnel = JsonNumber(cj, "fraction_in_funnel", w);
      c.fraction_control_in_Rmax = JsonNumber(cj, "fraction_control_in_Rmax", w);
      c.max_torque_Nm = JsonNumber(cj, "max_torque_Nm", w);
      c.certified_law = JsonBool(cj, "certified_law", w);
      if (cj.contains("terminal_pointing_error_deg")) {
        c.terminal_pointing_error_deg = PercentilesFromJson(cj, "terminal_pointing_error_deg", w);
      }
      (*r.monte_carlo)[name] = c;
    }
  }
  const json& stages = JsonArray(j, "stages", src);
  for (size_t i = 0; i < stages.size(); ++i) {
    const std::string w = src + ": stages[" + std::to_string(i) + "]";
    StageRecord s;
    s.stage = JsonString(stages[i], "stage", w);
    s.source = JsonString(stages[i], "source", w);
    s.status = Int(stages[i], "status", w);
    s.seconds = JsonNumber(stages[i], "seconds", w);
    r.stages.push_back(s);
  }
  r.rank = Int(j, "rank", src);
  r.threads = Int(j, "threads", src);
  r.wall_time_s = JsonNumber(j, "wall_time_s", src);
  return r;
}

void WriteCaseRecord(const fs::path& case_dir, const CaseRecord& record) {
  WriteFileAtomic(case_dir / "case.json", ToJson(record).dump(2) + "\n");
}

std::optional<CaseRecord> ReadCaseRecord(const fs::path& case_dir) {
  const fs::path path = case_dir / "case.json";
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  return CaseRecordFromJson(ReadJsonFile(path, "sweep"), path.string());
}

}  // namespace rcvs::sweep
