// core/json_io.h: every failure is an InputError that names the file and the field path.
#include "core/json_io.h"

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>

#include "core/error.h"

namespace rcvs {
namespace {

using nlohmann::json;

std::string InputErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(JsonIo, NamesTheMissingOrMistypedFieldUnderItsFile) {
  const json j = {{"mu", "fast"}, {"ok", true}, {"nodes", json::array({{{"t", 0.0}}})}, {"Q", {{1, 2}, {3}}}};
  EXPECT_EQ(InputErrorOf([&] { JsonNumber(j, "lambda_V", "runs/x/funnel.json"); }), "runs/x/funnel.json: lambda_V: missing");
  EXPECT_EQ(InputErrorOf([&] { JsonNumber(j, "mu", "runs/x/funnel.json"); }), "runs/x/funnel.json: mu: not a number");
  EXPECT_EQ(InputErrorOf([&] { JsonBool(j, "mu", "f.json"); }), "f.json: mu: not true/false");
  EXPECT_EQ(InputErrorOf([&] { JsonString(j, "ok", "f.json"); }), "f.json: ok: not a string");
  EXPECT_EQ(InputErrorOf([&] { JsonObject(j, "ok", "f.json"); }), "f.json: ok: not an object");
  EXPECT_EQ(InputErrorOf([&] { JsonInteger(j["nodes"][0], "t", "f.json: nodes[0]"); }), "f.json: nodes[0].t: not an integer");
  EXPECT_EQ(InputErrorOf([&] { JsonMatrix(j["nodes"][0], "Y", 3, 6, "f.json: nodes[0]"); }), "f.json: nodes[0].Y: missing");
  EXPECT_EQ(InputErrorOf([&] { JsonMatrix(j, "Q", 2, 2, "f.json"); }), "f.json: Q: row 1 must have 2 numbers");
  EXPECT_EQ(InputErrorOf([&] { JsonNumbers(j, "Q", "f.json"); }), "f.json: Q[0]: not a number");
  EXPECT_EQ(JsonNumber(j["nodes"][0], "t", "f.json: nodes[0]"), 0.0);
}

TEST(JsonIo, RejectsAnotherFormatTagByName) {
  EXPECT_EQ(InputErrorOf([] { RequireFormat(json{{"format", "rcvs.verify/2"}}, "rcvs.verify/1", "v.json"); }),
            "v.json: format is \"rcvs.verify/2\", expected \"rcvs.verify/1\" (written by another version of rcvs: re-run "
            "the stage that writes it)");
  EXPECT_EQ(InputErrorOf([] { RequireFormat(json::object(), "rcvs.verify/1", "v.json"); }), "v.json: format: missing");
  EXPECT_NO_THROW(RequireFormat(json{{"format", "rcvs.verify/1"}}, "rcvs.verify/1", "v.json"));
}

TEST(JsonIo, ReadJsonFileSaysMissingOrNotValidJson) {
  const std::filesystem::path p = std::filesystem::temp_directory_path() / ("rcvs_json_io_" + std::to_string(::getpid()) + ".json");
  std::filesystem::remove(p);
  EXPECT_EQ(InputErrorOf([&] { ReadJsonFile(p, "verify"); }), p.string() + ": missing (written by `rcvs verify`; run it first)");
  std::ofstream(p) << "{\"format\": ";
  EXPECT_EQ(InputErrorOf([&] { ReadJsonFile(p, "verify"); }).rfind(p.string() + ": not valid JSON (", 0), 0u);
  std::ofstream(p) << "{\"format\": \"x\"}";
  EXPECT_EQ(ReadJsonFile(p, "verify")["format"], "x");
  std::filesystem::remove(p);
}

}  // namespace
}  // namespace rcvs
