// The report's figure registry (src/report/figures.cc): each stem once, with a title and a
// builder, in the order FigureStems() and ReportArtifacts() list them.  Drawing the figures is
// tested through the binary in report_test.cc.
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "report/internal/figures.h"
#include "report/report.h"

namespace {

TEST(FigureRegistry, NamesEachStemOnceWithATitleAndABuilderInPageOrder) {
  const auto& registry = rcvs::report::internal::FigureRegistry();
  const auto& stems = rcvs::report::FigureStems();
  ASSERT_EQ(stems.size(), registry.size());
  std::set<std::string> seen;
  for (size_t i = 0; i < registry.size(); ++i) {
    EXPECT_EQ(registry[i].stem, stems[i]);
    EXPECT_TRUE(seen.insert(registry[i].stem).second) << registry[i].stem;
    EXPECT_FALSE(registry[i].title.empty()) << registry[i].stem;
    EXPECT_NE(registry[i].build, nullptr) << registry[i].stem;
  }
  EXPECT_EQ(stems.front(), "fig3_sample_images");
  EXPECT_EQ(rcvs::report::ReportArtifacts().size(), 1 + 2 * stems.size());
}

}  // namespace
