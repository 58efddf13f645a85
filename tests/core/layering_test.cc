// The layer order of the stage libraries, read from the build files and the sources themselves:
//   (L1) every folder src/<stage>/ with a CMakeLists.txt is a stage of RCVS_STAGES (the top
//        CMakeLists.txt), and every stage links (DEPS, PRIVATE_DEPS of rcvs_add_stage) only to
//        stages listed before it;
//   (L2) every `#include "<stage>/..."` of a file under src/<stage>/ names the stage itself or a
//        stage it links to, directly or through the stages it links to;
//   (L3) the synthesis and the camera model never reach the image stages: no stage that the
//        funnel links to (the certificate's code: funnel, sdp, errormodel, guidance, ...) and not
//        the camera stage link, even indirectly, to a stage that finds Embree, assimp or LibTorch
//        (find_package(embree|assimp|Torch) in its CMakeLists.txt).  A certificate is checked
//        without the renderer or the CNN; the camera geometry both sides share is the stage
//        `camera`, right above core.
// (L1) alone admits any downward link; (L3) is the rule that keeps the image branch (render,
// perception) and the synthesis branch (errormodel, sdp, funnel) apart although both sit between
// core and verify in RCVS_STAGES.  The negative tests build small trees that break each rule.
//
// The checker reads the files as text (standard library only, no project library).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "bad_scenarios.h"  // ReadText

namespace rcvs::layering_test {
namespace {

namespace fs = std::filesystem;
using rcvs::testing::ReadText;

// The stages whose reach (L3) keeps free of the image libraries.
const std::vector<std::string> kWithoutImageLibraries = {"funnel", "camera"};
// The third-party packages (find_package names) of the image stages.
const std::vector<std::string> kImageLibraries = {"embree", "assimp", "Torch"};

// CMake text without comments (a '#' to the end of the line; the build files put no '#' in strings).
std::string WithoutComments(const std::string& text) {
  std::string out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out += line.substr(0, line.find('#')) + "\n";
  return out;
}

std::vector<std::string> Words(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

struct Stage {
  std::vector<std::string> links;      // stages named rcvs_<stage> in DEPS or PRIVATE_DEPS
  std::vector<std::string> packages;   // find_package(<name> ...) of its CMakeLists.txt
};

struct Tree {
  std::vector<std::string> order;  // RCVS_STAGES
  std::map<std::string, Stage> stages;
};

Tree ReadTree(const fs::path& root) {
  Tree tree;
  const std::string top = WithoutComments(ReadText(root / "CMakeLists.txt"));
  std::smatch m;
  if (std::regex_search(top, m, std::regex(R"(set\(RCVS_STAGES([^)]*)\))"))) tree.order = Words(m[1]);
  for (const auto& stage : tree.order) {
    const fs::path file = root / "src" / stage / "CMakeLists.txt";
    if (!fs::exists(file)) continue;
    const std::string text = WithoutComments(ReadText(file));
    Stage st;
    const std::regex package(R"(find_package\(\s*([A-Za-z0-9_]+))");
    for (auto it = std::sregex_iterator(text.begin(), text.end(), package); it != std::sregex_iterator(); ++it)
      st.packages.push_back((*it)[1]);
    // rcvs_add_stage(<stage> SOURCES ... DEPS ... PRIVATE_DEPS ...) and target_link_libraries(rcvs_<stage> ...).
    const std::regex call(R"((rcvs_add_stage|target_link_libraries)\(([^)]*)\))");
    for (auto it = std::sregex_iterator(text.begin(), text.end(), call); it != std::sregex_iterator(); ++it) {
      bool in_links = (*it)[1] == "target_link_libraries";
      for (const auto& w : Words((*it)[2])) {
        if (w == "SOURCES") in_links = false;
        if (w == "DEPS" || w == "PRIVATE_DEPS" || w == "PUBLIC" || w == "PRIVATE" || w == "INTERFACE") in_links = true;
        if (in_links && w.rfind("rcvs_", 0) == 0 && w != "rcvs_" + stage) st.links.push_back(w.substr(5));
      }
    }
    tree.stages[stage] = st;
  }
  return tree;
}

// The stages `stage` links to, directly or through them.
std::set<std::string> Reach(const Tree& tree, const std::string& stage) {
  std::set<std::string> seen;
  std::vector<std::string> todo = {stage};
  while (!todo.empty()) {
    const std::string s = todo.back();
    todo.pop_back();
    const auto it = tree.stages.find(s);
    if (it == tree.stages.end()) continue;
    for (const auto& d : it->second.links)
      if (seen.insert(d).second) todo.push_back(d);
  }
  return seen;
}

// Every violation of (L1)–(L3) in the tree at root, one sentence each.
std::vector<std::string> LayeringViolations(const fs::path& root) {
  std::vector<std::string> out;
  const Tree tree = ReadTree(root);
  if (tree.order.empty()) return {"CMakeLists.txt: no set(RCVS_STAGES ...)"};
  auto index = [&](const std::string& s) {
    return std::find(tree.order.begin(), tree.order.end(), s) - tree.order.begin();
  };
  // (L1)
  for (const auto& entry : fs::directory_iterator(root / "src")) {
    const std::string name = entry.path().filename().string();
    if (entry.is_directory() && fs::exists(entry.path() / "CMakeLists.txt") && !tree.stages.count(name))
      out.push_back("src/" + name + "/ is not a stage of RCVS_STAGES");
  }
  for (const auto& [stage, st] : tree.stages) {
    for (const auto& d : st.links) {
      if (!tree.stages.count(d)) {
        out.push_back(stage + " links rcvs_" + d + ", which is not a stage");
      } else if (index(d) >= index(stage)) {
        out.push_back(stage + " links " + d + ", which RCVS_STAGES lists after it");
      }
    }
  }
  // (L2)
  const std::regex include(R"(^\s*#\s*include\s*"([A-Za-z0-9_]+)/)");
  for (const auto& [stage, st] : tree.stages) {
    const std::set<std::string> reach = Reach(tree, stage);
    for (const auto& entry : fs::recursive_directory_iterator(root / "src" / stage)) {
      const std::string ext = entry.path().extension().string();
      if (!entry.is_regular_file() || (ext != ".h" && ext != ".cc")) continue;
      std::ifstream in(entry.path());
      for (std::string line; std::getline(in, line);) {
        std::smatch m;
        if (!std::regex_search(line, m, include)) continue;
        const std::string to = m[1];
        if (to == stage || !tree.stages.count(to) || reach.count(to)) continue;
        out.push_back(fs::relative(entry.path(), root).string() + " includes " + to + "/, a stage " + stage +
                      " does not link to");
      }
    }
  }
  // (L3)
  for (const auto& top : kWithoutImageLibraries) {
    if (!tree.stages.count(top)) continue;
    std::set<std::string> side = Reach(tree, top);
    side.insert(top);
    for (const auto& s : side) {
      for (const auto& r : Reach(tree, s)) {
        for (const auto& pkg : tree.stages.at(r).packages) {
          if (std::find(kImageLibraries.begin(), kImageLibraries.end(), pkg) == kImageLibraries.end()) continue;
          const std::string why = s + " reaches " + r + ", which finds " + pkg;
          if (std::find(out.begin(), out.end(), why) == out.end()) out.push_back(why);
        }
      }
    }
  }
  return out;
}

std::string Joined(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) out += l + "\n";
  return out;
}

TEST(Layering, EveryStageIncludesAndLinksOnlyTheStagesBelowItAndTheSynthesisNoImageStage) {
  const fs::path root(RCVS_SOURCE_DIR);
  const Tree tree = ReadTree(root);
  ASSERT_GE(tree.stages.size(), 10u);  // the parser found the stages
  EXPECT_EQ(Joined(LayeringViolations(root)), "");
  // The camera model sits on core alone, and both branches project through it.
  ASSERT_TRUE(tree.stages.count("camera"));
  EXPECT_EQ(tree.stages.at("camera").links, std::vector<std::string>{"core"});
  EXPECT_TRUE(Reach(tree, "render").count("camera"));
  EXPECT_TRUE(Reach(tree, "funnel").count("camera"));
}

// The violations of a scratch tree: `files` (relative paths) written to a fresh folder under the
// temporary directory, checked, and removed.
std::string ViolationsOfTree(const std::string& name, const std::map<std::string, std::string>& files) {
  const fs::path root = fs::temp_directory_path() / ("rcvs_layering_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(root);
  for (const auto& [path, text] : files) {
    fs::create_directories((root / path).parent_path());
    std::ofstream(root / path) << text;
  }
  const std::string out = Joined(LayeringViolations(root));
  fs::remove_all(root);
  return out;
}

// The smallest tree with the three stage kinds of (L3): core, an image stage, the synthesis.
std::map<std::string, std::string> GoodTree() {
  return {
      {"CMakeLists.txt", "# Stages in data-flow order.\nset(RCVS_STAGES core camera render funnel)\n"},
      {"src/core/CMakeLists.txt", "rcvs_add_stage(core\n  SOURCES a.cc\n  DEPS Eigen3::Eigen)\n"},
      {"src/core/a.cc", "#include \"core/a.h\"\n"},
      {"src/camera/CMakeLists.txt", "rcvs_add_stage(camera SOURCES camera.cc DEPS rcvs_core)\n"},
      {"src/camera/camera.cc", "#include \"camera/camera.h\"\n#include \"core/a.h\"\n"},
      {"src/render/CMakeLists.txt",
       "find_package(embree 3.13 REQUIRED)  # the ray tracer\nrcvs_add_stage(render\n  SOURCES r.cc\n"
       "  DEPS rcvs_camera  # the camera model\n  PRIVATE_DEPS embree)\n"},
      {"src/render/r.cc", "#include \"render/r.h\"\n#include \"camera/camera.h\"\n#include <embree3/rtcore.h>\n"},
      {"src/funnel/CMakeLists.txt", "rcvs_add_stage(funnel SOURCES qmax.cc DEPS rcvs_camera)\n"},
      {"src/funnel/qmax.cc", "#include \"funnel/qmax.h\"\n#include \"camera/camera.h\"\n#include \"core/a.h\"\n"},
  };
}

TEST(NegativeLayering, AGoodTreeHasNoViolation) { EXPECT_EQ(ViolationsOfTree("good", GoodTree()), ""); }

// The synthesis linking the renderer for its camera (funnel → render, allowed by (L1) alone).
TEST(NegativeLayering, TheSynthesisLinkingTheRendererIsAViolation) {
  auto files = GoodTree();
  files["src/funnel/CMakeLists.txt"] = "rcvs_add_stage(funnel SOURCES qmax.cc DEPS rcvs_core rcvs_render)\n";
  files["src/funnel/qmax.cc"] = "#include \"funnel/qmax.h\"\n#include \"render/camera.h\"\n";
  EXPECT_EQ(ViolationsOfTree("synthesis_render", files), "funnel reaches render, which finds embree\n");
}

TEST(NegativeLayering, AnUndeclaredIncludeALinkUpwardsAndAnUnlistedStageAreViolations) {
  auto files = GoodTree();
  files["src/camera/camera.cc"] = "#include \"camera/camera.h\"\n  #  include \"funnel/qmax.h\"\n";
  files["src/core/CMakeLists.txt"] = "rcvs_add_stage(core SOURCES a.cc DEPS Eigen3::Eigen rcvs_camera)\n";
  files["src/extra/CMakeLists.txt"] = "rcvs_add_stage(extra SOURCES e.cc DEPS rcvs_core)\n";
  EXPECT_EQ(ViolationsOfTree("undeclared", files),
            "src/extra/ is not a stage of RCVS_STAGES\n"
            "core links camera, which RCVS_STAGES lists after it\n"
            "src/camera/camera.cc includes funnel/, a stage camera does not link to\n");
}

}  // namespace
}  // namespace rcvs::layering_test
