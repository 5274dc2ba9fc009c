// The stage profile (kernels/profile.h): nested stages exclude their inner ones, operations go to
// the innermost open stage, pool jobs count their threads' work, and nothing is recorded while
// the profile is off.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "kernels/profile.h"
#include "kernels/thread_pool.h"

namespace taihri::profile {
namespace {

void sleep_ms(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

// A pointer into `stages`, so it takes no temporary.
const Stage* find(std::vector<Stage>&&, const std::string&) = delete;
const Stage* find(const std::vector<Stage>& stages, const std::string& name) {
  for (const Stage& s : stages) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

class Profile : public ::testing::Test {
 protected:
  void SetUp() override {
    reset();
    set_enabled(true);
  }
  void TearDown() override {
    set_enabled(false);
    reset();
  }
};

TEST_F(Profile, NestedStagesExcludeInnerTimeAndOpsGoToTheInnermost) {
  double total = 0;
  {
    const auto start = std::chrono::steady_clock::now();
    Scope outer("outer");
    add_ops(10);
    sleep_ms(20);
    {
      const Scope inner("inner");
      add_ops(5);
      sleep_ms(40);
    }
    outer.close();
    total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    add_ops(1000);  // no stage open: dropped
  }
  const std::vector<Stage> all = stages();
  const Stage* outer = find(all, "outer");
  const Stage* inner = find(all, "inner");
  ASSERT_TRUE(outer && inner);
  EXPECT_EQ(outer->calls, 1);
  EXPECT_EQ(outer->ops, 10);
  EXPECT_EQ(inner->ops, 5);
  EXPECT_GE(inner->seconds, 0.039);
  EXPECT_GE(outer->seconds, 0.019);
  // The outer stage's own time is its wall time less the inner stage's.
  EXPECT_NEAR(outer->seconds + inner->seconds, total, 0.01);  // counting the inner time twice gives +0.04 s
}

TEST_F(Profile, PoolJobsCountEveryThreadsWork) {
  kernels::ThreadPool pool(2);
  {
    const Scope scope("job");
    pool.parallel_for(2, [](int64_t) { sleep_ms(50); });
  }
  const std::vector<Stage> all = stages();
  const Stage* job = find(all, "job");
  ASSERT_TRUE(job);
  EXPECT_EQ(job->threads, 2);
  // Both tasks slept 50 ms: about 100 thread-ms of work in about 50 ms of wall time when the
  // two ran side by side, 100 in 100 when one thread ran both.
  EXPECT_GE(job->busy_seconds, 0.099);
  EXPECT_LE(job->busy_seconds, 2 * job->seconds + 0.01);
}

TEST_F(Profile, PartsAddUpFromAnyThread) {
  kernels::ThreadPool pool(2);
  pool.parallel_for(8, [](int64_t) { add_part_seconds("part", 0.25); });
  const std::vector<Part> parts = profile::parts();
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_EQ(parts[0].name, "part");
  EXPECT_DOUBLE_EQ(parts[0].thread_seconds, 2.0);
}

TEST_F(Profile, NothingIsRecordedWhileOff) {
  set_enabled(false);
  {
    const Scope scope("off");
    add_ops(1);
    add_part_seconds("off part", 1);
  }
  EXPECT_TRUE(profile::stages().empty());
  EXPECT_TRUE(profile::parts().empty());
}

}  // namespace
}  // namespace taihri::profile
