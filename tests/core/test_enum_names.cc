#include <gtest/gtest.h>

#include "support/test_support.h"
#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/termination.h"

namespace vdbscan {
namespace {

enum class Fruit { Apple, BloodOrange };

}  // namespace

template <>
struct EnumNames<Fruit> {
  static constexpr const char* what = "fruit";
  static constexpr std::pair<Fruit, const char*> table[] = {{Fruit::Apple, "apple"},
                                                            {Fruit::BloodOrange, "blood-orange"}};
};

namespace {

TEST(EnumNames, NamesRoundTripAndUnknownNamesListTheChoices) {
  EXPECT_EQ(toString(Fruit::BloodOrange), "blood-orange");
  EXPECT_EQ(parseEnum<Fruit>("apple"), Fruit::Apple);
  EXPECT_EQ(enumNames<Fruit>(), (std::vector<std::string>{"apple", "blood-orange"}));
  EXPECT_EQ(enumNameList<Fruit>("|"), "apple|blood-orange");
  const std::string why = test::inputErrorOf([] { parseEnum<Fruit>("Apple"); });
  EXPECT_EQ(why, "unknown fruit 'Apple' (one of: apple, blood-orange)");
}

TEST(EnumNames, TerminationHasOneNamePerValue) {
  for (Termination t :
       {Termination::Converged, Termination::IterationLimit, Termination::NoProgress, Termination::Failed}) {
    EXPECT_EQ(parseEnum<Termination>(toString(t)), t);
  }
  EXPECT_TRUE(converged(Termination::Converged));
  EXPECT_FALSE(converged(Termination::IterationLimit));
}

}  // namespace
}  // namespace vdbscan
