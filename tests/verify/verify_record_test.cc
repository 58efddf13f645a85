// verify/verify_record.h: verify.json read back with its verdicts typed and every failure named.
#include "verify/verify_record.h"

#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"

namespace rcvs::verify {
namespace {

using nlohmann::json;

json GoodVerifyJson() {
  return {{"format", "rcvs.verify/1"},
          {"certified", true},
          {"passed", false},
          {"ranks", 2},
          {"monte_carlo", {{"model", {{"runs", 4}, {"fraction_in_funnel", 1.0}, {"fraction_control_in_Rmax", 1.0}}}}},
          {"terminal_pointing", {{"certified_bound_deg", 4.97}, {"first_order_deg", 4.5}}}};
}

std::string InputErrorOf(const json& j) {
  try {
    VerifyRecordFromJson(j, "runs/x/verify.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(VerifyRecord, ReadsTheVerdictsAsTypedFields) {
  const VerifyRecord v = VerifyRecordFromJson(GoodVerifyJson(), "runs/x/verify.json");
  EXPECT_TRUE(v.certified);
  EXPECT_FALSE(v.passed);
  EXPECT_EQ(v.ranks, 2);
  ASSERT_TRUE(v.terminal_pointing.has_value());
  EXPECT_EQ(v.terminal_pointing->certified_bound_deg, 4.97);
  EXPECT_EQ(v.monte_carlo["model"]["runs"], 4);
  EXPECT_TRUE(v.dense_check.is_null());
  // Files before "passed" and "ranks": passed is the certificate's verdict, one rank.
  json old = GoodVerifyJson();
  old.erase("passed");
  old.erase("ranks");
  const VerifyRecord o = VerifyRecordFromJson(old, "v.json");
  EXPECT_TRUE(o.passed);
  EXPECT_EQ(o.ranks, 1);
}

TEST(VerifyRecord, NamesAMissingOrMistypedField) {
  json j = GoodVerifyJson();
  j["format"] = "rcvs.verify/0";
  EXPECT_EQ(InputErrorOf(j).rfind("runs/x/verify.json: format is \"rcvs.verify/0\", expected \"rcvs.verify/1\"", 0), 0u);
  j = GoodVerifyJson();
  j["certified"] = "yes";
  EXPECT_EQ(InputErrorOf(j), "runs/x/verify.json: certified: not true/false");
  j = GoodVerifyJson();
  j["monte_carlo"]["model"].erase("runs");
  EXPECT_EQ(InputErrorOf(j), "runs/x/verify.json: monte_carlo.model.runs: missing");
  j = GoodVerifyJson();
  j["monte_carlo"]["vision"] = 3;
  EXPECT_EQ(InputErrorOf(j), "runs/x/verify.json: monte_carlo.vision: not an object");
  j = GoodVerifyJson();
  j["terminal_pointing"].erase("first_order_deg");
  EXPECT_EQ(InputErrorOf(j), "runs/x/verify.json: terminal_pointing.first_order_deg: missing");
}

}  // namespace
}  // namespace rcvs::verify
