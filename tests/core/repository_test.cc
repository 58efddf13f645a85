// The repository is self-contained: its code, docs, tests and scripts cite the paper's numbers
// ("paper Eq. 54", "paper Sect. II.B") and sections of its own documents ("docs/theory.md item 2",
// "docs/verify.md § Vision in the loop"), never a contract document, style guide or issue
// tracker that a reader of the repository does not have.  The test reads every source and
// Markdown file below the listed folders (plus README.md and CMakeLists.txt) and names file:line
// of each line that cites one.
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace rcvs {
namespace {

namespace fs = std::filesystem;

// One pattern per kind of reference to a document outside the repository.  Each is spelt so that
// this file's own text does not match it.
struct OutsideReference {
  std::string needle;  // cheap substring test before the regex (std::regex is slow)
  std::regex pattern;
  std::string what;
};

const std::vector<OutsideReference>& OutsideReferences() {
  static const std::vector<OutsideReference> refs = {
      {"SP" "EC", std::regex("\\bSP" "EC\\b"),
       "the contract document (cite docs/theory.md or the paper)"},
      {"ssue", std::regex("[Ii]ssue #?[0-9]"),
       "an issue number (cite the docs/ section of the feature)"},
      {"STYLE", std::regex("\\bSTYLE\\.md\\b"), "the style guide outside the repository"},
      {"shared/", std::regex("shared/" "paper"), "a path outside the repository (name the paper)"},
  };
  return refs;
}

bool IsScanned(const fs::path& p) {
  static const std::set<std::string> exts = {".cc", ".cpp", ".h", ".hpp", ".py", ".md", ".txt",
                                             ".cmake", ".sh", ".toml"};
  return exts.count(p.extension().string()) > 0;
}

TEST(Repository, CitesNothingOutsideIt) {
  const fs::path root(RCVS_SOURCE_DIR);
  std::vector<fs::path> files = {root / "README.md", root / "CMakeLists.txt"};
  for (const char* dir : {"src", "app", "include", "docs", "python", "tests", "bench", "scripts",
                          "examples", "scenarios", "sweeps"}) {
    const fs::path d = root / dir;
    if (!fs::is_directory(d)) continue;
    for (const auto& entry : fs::recursive_directory_iterator(d)) {
      if (entry.is_regular_file() && IsScanned(entry.path())) files.push_back(entry.path());
    }
  }
  ASSERT_GT(files.size(), 100u) << "too few files below " << root << ": wrong RCVS_SOURCE_DIR?";

  int hits = 0;
  for (const fs::path& f : files) {
    std::ifstream in(f);
    ASSERT_TRUE(in) << "cannot read " << f;
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
      for (const auto& ref : OutsideReferences()) {
        if (line.find(ref.needle) == std::string::npos) continue;
        if (!std::regex_search(line, ref.pattern)) continue;
        ++hits;
        ADD_FAILURE() << fs::relative(f, root).string() << ":" << n << ": cites " << ref.what
                      << ": " << line;
      }
    }
  }
  EXPECT_EQ(hits, 0) << "lines citing documents outside the repository (listed above)";
}

}  // namespace
}  // namespace rcvs
