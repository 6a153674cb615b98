// Counting heap allocations in a test: every call of the global operator new / new[] (any thread,
// any size) increments one counter. Link the target hdt_test_alloc_counter into the test program:
// its alloc_counter.cpp replaces the global allocation functions, and a program may replace them in
// exactly one translation unit.
//
//   const hdtorque::test::AllocationCount rt;
//   for (...) thing.step();          // the code that must not allocate
//   EXPECT_EQ(rt.count(), 0);
#pragma once

namespace hdtorque::test {

// Calls of global operator new / new[] since the program started.
long allocations_so_far();

// The allocations since this object was made.
class AllocationCount {
 public:
  AllocationCount() : start_(allocations_so_far()) {}
  long count() const { return allocations_so_far() - start_; }

 private:
  long start_;
};

}  // namespace hdtorque::test
