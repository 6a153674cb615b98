// Status / Result<T> (common/result.h): ok or a message, the value only when ok.
#include "common/result.h"

#include <gtest/gtest.h>

#include <memory>
#include <string>

namespace hdtorque {
namespace {

Status check_positive(int v) {
  if (v <= 0) return Failure{"value " + std::to_string(v) + " is not positive"};
  return {};
}

Result<int> half_of_even(int v) {
  if (v % 2 != 0) return Failure{std::to_string(v) + " is odd"};
  return v / 2;
}

TEST(Status, default_is_ok_with_no_message) {
  const Status s;
  EXPECT_TRUE(s.ok());
  EXPECT_TRUE(static_cast<bool>(s));
  EXPECT_EQ(s.message(), "");
}

TEST(Status, failure_carries_its_message) {
  EXPECT_TRUE(check_positive(3).ok());
  const Status s = check_positive(-2);
  EXPECT_FALSE(s.ok());
  EXPECT_FALSE(static_cast<bool>(s));
  EXPECT_EQ(s.message(), "value -2 is not positive");
}

TEST(Result, value_when_ok) {
  const Result<int> r = half_of_even(8);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.value(), 4);
  EXPECT_EQ(*r, 4);
  EXPECT_EQ(r.message(), "");
  EXPECT_TRUE(r.status().ok());
}

TEST(Result, message_when_failed) {
  const Result<int> r = half_of_even(7);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.message(), "7 is odd");
  EXPECT_EQ(r.value_or(-1), -1);
  const Status s = r.status();
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.message(), "7 is odd");
}

TEST(Result, holds_move_only_values) {
  Result<std::unique_ptr<int>> r = std::make_unique<int>(5);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(**r, 5);
  const std::unique_ptr<int> p = std::move(r).value();
  EXPECT_EQ(*p, 5);
}

TEST(Result, member_access_through_arrow) {
  const Result<std::string> r = std::string("abc");
  EXPECT_EQ(r->size(), 3u);
}

}  // namespace
}  // namespace hdtorque
