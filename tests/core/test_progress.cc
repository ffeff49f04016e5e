#include <gtest/gtest.h>

#include "vdbscan/core/error.h"
#include "vdbscan/core/progress.h"

namespace vdbscan {
namespace {

struct Recorder : Progress {
  std::vector<std::string> stages;
  std::vector<double> fractions;
  int ends = 0;
  void begin(const std::string& s) override { stages.push_back(s); }
  bool update(double f) override {
    fractions.push_back(f);
    return Progress::update(f);
  }
  void end() override { ++ends; }
};

TEST(Progress, StageReportsAndCancels) {
  Recorder r;
  {
    ProgressStage stage(&r, "carving");
    stage.update(0.5);
    r.requestCancel();
    EXPECT_THROW(stage.update(0.75), Cancelled);
  }
  EXPECT_EQ(r.stages, std::vector<std::string>{"carving"});
  EXPECT_EQ(r.fractions, (std::vector<double>{0.5, 0.75}));
  EXPECT_EQ(r.ends, 1);
  EXPECT_TRUE(r.wasInterrupted(80));
  EXPECT_NO_THROW(reportOrThrow(nullptr, 0.3));
}

TEST(Progress, InputErrorNamesFileAndLine) {
  EXPECT_STREQ(InputError("cams.txt", 3, "expected 12 numbers").what(), "cams.txt:3: expected 12 numbers");
  EXPECT_STREQ(InputError("cams.txt", 0, "empty").what(), "cams.txt: empty");
}

}  // namespace
}  // namespace vdbscan
