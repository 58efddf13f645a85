// The corpus of malformed scenario files (tests/core/data/bad_scenarios/), read by the scenario
// parser's tests and by the CLI's: each file says on its first lines what the error must be.
#pragma once

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace rcvs::testing {

/// The whole file; a test failure (and "") when it cannot be read.
inline std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << "cannot read " << path;
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline std::filesystem::path CorpusDir() { return std::filesystem::path(RCVS_TEST_DATA_DIR) / "bad_scenarios"; }

}  // namespace rcvs::testing
