#include "runtime/taihri/watchdog.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <climits>
#include <cstring>
#include <thread>
#include <vector>

#include "taihri/error.h"

namespace taihri {

namespace {

using Clock = std::chrono::steady_clock;

std::string errno_text(const char* call) { return std::string(call) + ": " + std::strerror(errno); }

bool write_all(int fd, const std::vector<uint8_t>& bytes) {
  for (size_t done = 0; done < bytes.size();) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += size_t(n);
  }
  return true;
}

// The child's side: never returns, so that neither an exception nor a return runs the parent's
// code (its stack is the parent's) in the child. _exit skips atexit handlers: no flushing of
// the parent's stdio buffers twice, no LeakSanitizer report, no libFuzzer exit hook.
[[noreturn]] void run_child(const std::function<nlohmann::json()>& work, int result_fd) {
  // A concurrent fork on another thread of the parent copies this pipe's ends too: closing what
  // the child inherited keeps such a sibling from holding another call's pipe open past its end.
  if (result_fd > 3) ::close_range(3, unsigned(result_fd - 1), 0);
  ::close_range(unsigned(std::max(result_fd + 1, 3)), ~0u, 0);
  // The parent may close the pipe before reading all of it: a failed write, not a signal.
  ::signal(SIGPIPE, SIG_IGN);
  // A crash is reported by the parent; a core file of the child would be clutter.
  const rlimit no_core{0, 0};
  ::setrlimit(RLIMIT_CORE, &no_core);
  nlohmann::json message;
  try {
    message["value"] = work();
  } catch (const Error& e) {
    message = {{"error", e.what()}};
  } catch (const std::exception& e) {
    message = {{"crash", std::string("an exception that is not taihri::Error escaped: ") + e.what()}};
  } catch (...) {
    message = {{"crash", "an exception that is not taihri::Error escaped"}};
  }
  std::vector<uint8_t> bytes;
  try {
    bytes = nlohmann::json::to_cbor(message);
  } catch (...) {
    ::_exit(2);
  }
  ::_exit(write_all(result_fd, bytes) ? 0 : 1);
}

std::string describe_end(int status) {
  if (WIFSIGNALED(status)) {
    const int signal_number = WTERMSIG(status);
    const char* name = ::strsignal(signal_number);
    return "killed by signal " + std::to_string(signal_number) + (name ? std::string(" (") + name + ")" : "");
  }
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status)) + " without a result";
  return "ended without a result";
}

// Reaps the child: waits until `deadline` for it to exit by itself, then kills it. Returns
// whether it exited in time; `status` is waitpid's, or -1 where the caller's SIGCHLD setting
// (SIG_IGN) reaped it first. A child that closed its pipe is exiting, done within tens of
// microseconds: the first waits are that short, so that reaping does not cost more than the fork.
bool reap(pid_t pid, Clock::time_point deadline, int& status) {
  for (std::chrono::microseconds pause(10);; pause = std::min(2 * pause, std::chrono::microseconds(1000))) {
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) return true;
    if (r < 0 && errno != EINTR) {
      status = -1;
      return true;
    }
    if (r == 0 && Clock::now() >= deadline) break;
    if (r == 0) std::this_thread::sleep_for(pause);
  }
  ::kill(pid, SIGKILL);
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return false;
}

}  // namespace

WatchdogOutcome run_with_deadline(const std::function<nlohmann::json()>& work, std::chrono::milliseconds deadline) {
  WatchdogOutcome outcome;
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    outcome.message = errno_text("pipe2");
    return outcome;
  }
  const Clock::time_point end = Clock::now() + deadline;
  const pid_t pid = ::fork();
  if (pid < 0) {
    outcome.message = errno_text("fork");
    ::close(fds[0]);
    ::close(fds[1]);
    return outcome;
  }
  if (pid == 0) {
    ::close(fds[0]);
    run_child(work, fds[1]);
  }
  ::close(fds[1]);

  // Everything the child writes, until it closes the pipe (by exiting) or the deadline.
  std::vector<uint8_t> bytes;
  bool finished = false;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count();
    if (left <= 0) break;
    pollfd p{fds[0], POLLIN, 0};
    const int ready = ::poll(&p, 1, int(std::min<long long>(left, INT_MAX)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) break;  // the deadline (or a poll failure, which no retry mends)
    uint8_t chunk[16384];
    const ssize_t n = ::read(fds[0], chunk, sizeof chunk);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      finished = n == 0;
      break;
    }
    bytes.insert(bytes.end(), chunk, chunk + n);
  }
  ::close(fds[0]);
  int status = 0;
  const bool exited = reap(pid, finished ? end : Clock::now(), status);
  if (!finished || !exited) {
    outcome.status = WatchdogOutcome::Status::kTimedOut;
    return outcome;
  }
  outcome.status = WatchdogOutcome::Status::kCrashed;
  const bool exited_cleanly = status == -1 || (WIFEXITED(status) && WEXITSTATUS(status) == 0);
  if (!exited_cleanly) {
    outcome.message = describe_end(status);
    return outcome;
  }
  const nlohmann::json message = nlohmann::json::from_cbor(bytes, true, false);
  if (message.is_object() && message.contains("value")) {
    outcome.status = WatchdogOutcome::Status::kReturned;
    outcome.value = message.at("value");
  } else if (message.is_object() && message.contains("error") && message["error"].is_string()) {
    outcome.status = WatchdogOutcome::Status::kThrew;
    outcome.message = message.at("error").get<std::string>();
  } else if (message.is_object() && message.contains("crash") && message["crash"].is_string()) {
    outcome.message = message.at("crash").get<std::string>();
  } else {
    outcome.message = "ended without a readable result";
  }
  return outcome;
}

}  // namespace taihri
