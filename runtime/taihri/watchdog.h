// Running a third-party reader that may never return (OpenCV's YAML reader loops on some
// malformed inputs) with a bound on its time: the work runs in a forked child process, which
// can be killed, where a thread could not be stopped.
#pragma once

#include <chrono>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

namespace taihri {

// How work given to run_with_deadline ended.
struct WatchdogOutcome {
  enum class Status {
    kReturned,    // `value` is what the work returned
    kThrew,       // the work threw taihri::Error; `message` is its what()
    kTimedOut,    // still running at the deadline: killed
    kCrashed,     // ended without a result; `message` says how ("killed by signal 11 (...)")
    kNotStarted,  // no child process could be made; `message` names the failing call
  };
  Status status = Status::kNotStarted;
  nlohmann::json value;
  std::string message;
};

// Runs `work` in a child process forked from this one and waits at most `deadline` for it; the
// child is always reaped before this returns. Only the calling thread exists in the child, so
// the work must not wait for other threads (a thread pool) or take locks they may have held at
// the fork: glibc's malloc is safe there, and the child closes every inherited descriptor but
// the standard three and its own pipe. The value travels as CBOR, nlohmann's binary JSON, which
// keeps every double exactly (text JSON has no NaN or infinity). The price is a fork, which copies the page tables
// of the process's anonymous memory (a file mapping like the model's is not copied; measured in
// docs/frames.md): it suits an input read once per file or request, not an inner loop.
WatchdogOutcome run_with_deadline(const std::function<nlohmann::json()>& work, std::chrono::milliseconds deadline);

}  // namespace taihri
