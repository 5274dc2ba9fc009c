// run_with_deadline, the watchdog around OpenCV's calibration reader: work that returns, throws,
// crashes, exits or never ends, under signals and from several threads at once; the parent
// always gets an outcome within about the deadline and no child is left behind.
#include "runtime/taihri/watchdog.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <thread>
#include <vector>

#include "taihri/error.h"

namespace taihri {
namespace {

using std::chrono::milliseconds;
using Status = WatchdogOutcome::Status;

// No child of this process is left, running or as a zombie.
void expect_no_children() {
  errno = 0;
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1);
  EXPECT_EQ(errno, ECHILD);
}

uint64_t bits(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

TEST(Watchdog, TheReturnedValuePassesThroughExactly) {
  const double values[] = {0.1, -0.0, 1e-310, std::numeric_limits<double>::max(),
                           std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()};
  // More than a pipe holds (64 KiB), so that both ends go through partial writes and reads.
  const std::string large(1 << 20, 'x');
  const WatchdogOutcome outcome = run_with_deadline(
      [&] {
        nlohmann::json v = {{"text", large}, {"numbers", nlohmann::json::array()}};
        for (double d : values) v["numbers"].push_back(d);
        return v;
      },
      milliseconds(5000));
  ASSERT_EQ(outcome.status, Status::kReturned) << outcome.message;
  EXPECT_EQ(outcome.value.at("text").get<std::string>(), large);
  ASSERT_EQ(outcome.value.at("numbers").size(), std::size(values));
  for (size_t i = 0; i < std::size(values); ++i) {
    EXPECT_EQ(bits(outcome.value["numbers"][i].get<double>()), bits(values[i])) << values[i];
  }
  expect_no_children();
}

TEST(Watchdog, WorkThatNeverEndsIsKilledAtTheDeadline) {
  const auto start = std::chrono::steady_clock::now();
  const WatchdogOutcome outcome = run_with_deadline(
      [] {
        volatile bool spin = true;
        while (spin) {
        }
        return nlohmann::json();
      },
      milliseconds(300));
  const auto took = std::chrono::steady_clock::now() - start;
  EXPECT_EQ(outcome.status, Status::kTimedOut);
  EXPECT_GE(took, milliseconds(300));
  EXPECT_LT(took, milliseconds(1300));
  expect_no_children();
}

TEST(Watchdog, ATaihriErrorKeepsItsMessage) {
  const WatchdogOutcome outcome =
      run_with_deadline([]() -> nlohmann::json { throw Error("cam.yaml:3: 'K' must hold 9 numbers"); },
                        milliseconds(5000));
  EXPECT_EQ(outcome.status, Status::kThrew);
  EXPECT_EQ(outcome.message, "cam.yaml:3: 'K' must hold 9 numbers");
  expect_no_children();
}

// A crash, an exit without a result or another exception ends the child, not the caller.
TEST(Watchdog, ACrashingChildIsReportedAndTheCallerGoesOn) {
  struct Case {
    std::function<nlohmann::json()> work;
    std::string fragment;  // of the message; sanitizer builds turn signals into exits
  };
  const std::vector<Case> cases = {
      {[]() -> nlohmann::json { std::abort(); }, ""},
      {[]() -> nlohmann::json {
         ::raise(SIGSEGV);
         return 1;
       },
       ""},
      {[]() -> nlohmann::json { ::_exit(3); }, "exited with status 3 without a result"},
      {[]() -> nlohmann::json { throw std::length_error("basic_string::_M_create"); },
       "an exception that is not taihri::Error escaped: basic_string::_M_create"},
  };
  for (const Case& c : cases) {
    const WatchdogOutcome outcome = run_with_deadline(c.work, milliseconds(5000));
    EXPECT_EQ(outcome.status, Status::kCrashed) << outcome.message;
    EXPECT_FALSE(outcome.message.empty());
    EXPECT_NE(outcome.message.find(c.fragment), std::string::npos) << outcome.message;
  }
  EXPECT_EQ(run_with_deadline([] { return nlohmann::json(7); }, milliseconds(5000)).value, 7);
  expect_no_children();
}

// Signals arriving while the caller waits (poll, read and waitpid see EINTR) change nothing.
TEST(Watchdog, SignalsDuringTheWaitAreRetried) {
  struct sigaction tick {};
  tick.sa_handler = [](int) {};
  struct sigaction previous {};
  ASSERT_EQ(::sigaction(SIGALRM, &tick, &previous), 0);  // no SA_RESTART: calls fail with EINTR
  const itimerval every_5_ms{{0, 5000}, {0, 5000}};
  ASSERT_EQ(::setitimer(ITIMER_REAL, &every_5_ms, nullptr), 0);
  const WatchdogOutcome outcome = run_with_deadline(
      [] {
        std::this_thread::sleep_for(milliseconds(200));
        return nlohmann::json("done");
      },
      milliseconds(5000));
  const itimerval off{};
  ::setitimer(ITIMER_REAL, &off, nullptr);
  ::sigaction(SIGALRM, &previous, nullptr);
  EXPECT_EQ(outcome.status, Status::kReturned) << outcome.message;
  EXPECT_EQ(outcome.value, "done");
  expect_no_children();
}

// Threads forking at once: each gets its own child's result, and a sibling child that inherited
// another call's pipe does not hold that call up (a short deadline would show it as a timeout).
// Under the emulator a fork of this process costs tens of milliseconds and four at once contend,
// so the fast calls get the slow ones' deadline there: the native run checks the sibling effect.
TEST(Watchdog, CallsFromSeveralThreadsGetTheirOwnResults) {
  const milliseconds fast_deadline(TAIHRI_EMULATED ? 5000 : 1000);
  std::vector<std::thread> threads;
  std::vector<int> wrong(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([t, &wrong, fast_deadline] {
      for (int i = 0; i < 12; ++i) {
        const int id = t * 1000 + i;
        const bool slow = id % 7 == 0;  // outlives the fast calls' deadline
        const WatchdogOutcome outcome = run_with_deadline(
            [id, slow] {
              if (slow) std::this_thread::sleep_for(milliseconds(1500));
              return nlohmann::json(id);
            },
            slow ? milliseconds(5000) : fast_deadline);
        if (outcome.status != Status::kReturned || outcome.value != id) ++wrong[size_t(t)];
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(wrong, std::vector<int>(4, 0));
  expect_no_children();
}

}  // namespace
}  // namespace taihri
