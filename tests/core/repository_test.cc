// The repository is self-contained: its code, docs, tests and scripts cite the paper's numbers
// ("paper Eq. 54", "paper Sect. II.B") and sections of its own documents ("docs/theory.md item 2",
// "docs/verify.md § Vision in the loop"), never a contract document, style guide or issue
// tracker that a reader of the repository does not have, nor words a reader cannot check ("this
// machine", a session, a prototype, history in the code's comments).  The test reads every source and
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

// One pattern per kind of reference to a document outside the repository (this file itself is not
// scanned: it names them).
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
      // Words a reader cannot check: a measurement names its machine and date (docs/), never
      // "this machine"; nothing cites the brief, a session or a prototype outside the repository.
      {"machine", std::regex("\\b[Tt]his (shared )?(2-core )?mach" "ine\\b"),
       "\"this machine\" (name the machine and the date, or say \"this host\" for the running one)"},
      {"machine", std::regex("\\b(the|a) shared (2-core )?mach" "ine\\b"), "an unnamed shared machine (name it and the date)"},
      {"brief", std::regex("\\(br" "ief\\)|\\b[Tt]he br" "ief\\b"), "the brief (say what and why)"},
      {"rototype", std::regex("\\b[Pp]rot" "otype\\b"), "a prototype outside the repository (cite what is here)"},
      {"ession", std::regex("\\b([Tt]his|[Ll]ast|[Ee]arlier|[Pp]revious|[Nn]ext) sess" "ion\\b"), "a working session"},
      {"version", std::regex("\\b[Ee]arlier vers" "ions?\\b|\\bevery earlier vers" "ion\\b"),
       "history (say what the code does; a change's record is the version table of docs/sweep.md)"},
  };
  return refs;
}

// Patterns for code only (src/, app/, include/, python/, tests/, bench/, scripts/ and the CMake
// files): a changelog in a comment ("Code version 2: ...") belongs to docs/sweep.md § Code
// versions, a measurement with its date to docs/.
const std::vector<OutsideReference>& CodeOnlyReferences() {
  static const std::vector<OutsideReference> refs = {
      {"ode version", std::regex("[Cc]ode vers" "ion [0-9]+:"), "a changelog in a comment (docs/sweep.md § Code versions)"},
      {"measured on", std::regex("\\bmeasured on (the|a|this)\\b"), "a measurement in code (put it in docs/ with its date and machine)"},
      {"reviously", std::regex("\\b[Pp]reviou" "sly\\b|\\b[Ff]orme" "rly\\b"), "history in a comment (say what and why)"},
  };
  return refs;
}

bool IsCode(const fs::path& root, const fs::path& f) {
  const std::string rel = fs::relative(f, root).generic_string();
  return rel.rfind("docs/", 0) != 0 && f.extension() != ".md";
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
      // This file names the phrases it looks for.
      if (entry.path().filename() == "repository_test.cc") continue;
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
      auto check = [&](const std::vector<OutsideReference>& refs) {
        for (const auto& ref : refs) {
          if (line.find(ref.needle) == std::string::npos) continue;
          if (!std::regex_search(line, ref.pattern)) continue;
          ++hits;
          ADD_FAILURE() << fs::relative(f, root).string() << ":" << n << ": cites " << ref.what << ": " << line;
        }
      };
      check(OutsideReferences());
      if (IsCode(root, f)) check(CodeOnlyReferences());
    }
  }
  EXPECT_EQ(hits, 0) << "lines citing documents outside the repository (listed above)";
}

}  // namespace
}  // namespace rcvs
