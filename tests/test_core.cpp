// Core utilities: the low-discrepancy sequences the visibility samples are drawn from, the
// progress display and cancellation polling.
#include <doctest/doctest.h>

#include "core/cancel.h"
#include "core/log.h"
#include "core/random.h"

#include <vector>

#include <set>
#include <utility>

using namespace hrad;

TEST_CASE("radicalInverse2 and sobol2 form a (0,2)-sequence") {
  // Every block of 2^m consecutive points, starting at a multiple of 2^m, puts exactly one
  // point in each elementary interval [a 2^-j, (a + 1) 2^-j) x [b 2^-(m-j), (b + 1) 2^-(m-j)).
  // Indices run past the table of first values, and scrambles (XOR of the same bits in every
  // point) keep the property.
  for (uint32_t scramble : {0u, 0x9e3779b9u})
    for (int m = 1; m <= 7; ++m) {
      const uint32_t block = 1u << m;
      for (uint32_t start : {0u, block, 64u - (64u % block), 1000u * block})
        for (int j = 0; j <= m; ++j) {
          std::set<std::pair<uint32_t, uint32_t>> cells;
          for (uint32_t i = start; i < start + block; ++i) {
            const double u = radicalInverse2(i, scramble), v = sobol2(i, scramble ^ 0x5bd1e995u);
            REQUIRE(u >= 0.0);
            REQUIRE(u < 1.0);
            REQUIRE(v >= 0.0);
            REQUIRE(v < 1.0);
            cells.insert({uint32_t(u * double(1u << j)), uint32_t(v * double(1u << (m - j)))});
          }
          CHECK(cells.size() == block);
        }
    }
}

TEST_CASE("the tables of first values match the generators, across the tables' end") {
  for (uint32_t i = 0; i < 600; ++i) {
    CHECK(sobol2(i) == double(sobol2Bits(i)) * 0x1.0p-32);
    CHECK(radicalInverse2(i, 0x9e3779b9u) == double(reverseBits(i) ^ 0x9e3779b9u) * 0x1.0p-32);
  }
  // The radical inverse: 1/2, 1/4, 3/4, then 1/8 ...; bit reversal of the top bit and of all
  CHECK(radicalInverse2(1) == 0.5);
  CHECK(radicalInverse2(2) == 0.25);
  CHECK(radicalInverse2(3) == 0.75);
  CHECK(radicalInverse2(4) == 0.125);
  CHECK(reverseBits(0x80000000u) == 1u);
  CHECK(reverseBits(0x12345678u) == 0x1e6a2c48u);
  // Sobol's second dimension in index (not Gray-code) order: direction numbers 1/2, 3/4, 5/8
  const double expected[8] = {0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875};
  for (uint32_t i = 0; i < 8; ++i) CHECK(sobol2(i) == expected[i]);
}

TEST_CASE("progress lines: bar, percentage, time so far and the time left") {
  CHECK(progressLine("linking", 25, 100, 2.0, false) ==
        "linking [#######                       ]  25% 2.0s, 6.0s left");
  // Final: no time left; nothing done yet: no estimate
  CHECK(progressLine("linking", 100, 100, 8.04, true) ==
        "linking [##############################] 100% 8.0s");
  CHECK(progressLine("x", 0, 10, 1.5, false) == "x [                              ]   0% 1.5s");
  // Stopped part-way, the final line shows how far it got; more than the total counts as all
  CHECK(progressLine("x", 5, 10, 1.0, true) == "x [###############               ]  50% 1.0s");
  CHECK(progressLine("x", 12, 10, 1.0, false) == progressLine("x", 10, 10, 1.0, false));
  // An unknown total: the label and the time
  CHECK(progressLine("linking: grouping patches", 4096, 0, 3.25, false) ==
        "linking: grouping patches 3.2s");
}

namespace {
std::vector<ProgressStage> gStages;
void recordStage(const ProgressStage &s) {
  gStages.push_back(s);
}
}  // namespace

TEST_CASE("progress stages: restart ends one stage and starts the next, each with its count") {
  gStages.clear();
  setProgressObserver(recordStage);
  {
    Progress p("a", 3);
    p.update(), p.update(2);
    p.restart("b", 10);
    p.update(4);
    p.restart("c", 0);
    p.update(7);
  }  // ends "c"
  {
    Progress q("d", 5);
    q.update(5);
    q.done();
    q.done();  // once
  }
  setProgressObserver(nullptr);
  REQUIRE(gStages.size() == 4);
  CHECK(gStages[0].label == "a");
  CHECK(gStages[0].done == 3);
  CHECK(gStages[0].total == 3);
  CHECK(gStages[1].label == "b");
  CHECK(gStages[1].done == 4);
  CHECK(gStages[1].total == 10);
  CHECK(gStages[2].label == "c");
  CHECK(gStages[2].done == 7);
  CHECK(gStages[2].total == 0);
  CHECK(gStages[3].label == "d");
  CHECK(gStages[3].done == 5);
}

TEST_CASE("CancelPoll: stops once the flag is set, and says whether anything was skipped") {
  CancelPoll none(nullptr);
  CHECK_FALSE(none.stop());
  CHECK_NOTHROW(none.throwIfStopped());
  std::atomic<bool> flag{false};
  CancelPoll poll(&flag);
  CHECK_FALSE(poll.stop());
  CHECK_FALSE(poll.stopped());
  CHECK_NOTHROW(poll.throwIfStopped());
  flag = true;
  CHECK(poll.stop());
  CHECK(poll.stopped());
  flag = false;  // remembered: something was skipped
  CHECK(poll.stopped());
  CHECK_THROWS_AS(poll.throwIfStopped(), Interrupted);
}
