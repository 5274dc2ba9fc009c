// The model side of `taihri serve`: `parallel` Sessions of one model file (each maps the file; the
// OS page cache holds its pages once) and a bounded first-come-first-served queue in front of
// them. A request past its deadline leaves the queue without running the model, since its client
// has been told 504 and the run would only delay the requests behind it.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "taihri/session.h"

namespace taihri::app {

class SessionPool {
 public:
  using Clock = std::chrono::steady_clock;

  // Opens `parallel` sessions; at most `queue_capacity` requests wait while all of them run.
  SessionPool(const std::string& model_path, const SessionOptions& options, int parallel, int queue_capacity);

  // A request's place: waiting in the queue until it holds a session, then holding it until the
  // place is destroyed.
  class Place {
   public:
    ~Place();
    Place(const Place&) = delete;
    Place& operator=(const Place&) = delete;

    // Waits for a session, in arrival order, until `deadline`; nullptr when the deadline came
    // first (the place is then given up).
    Session* wait_for_session(Clock::time_point deadline);

   private:
    friend class SessionPool;
    Place(SessionPool& pool, uint64_t ticket) : pool_(pool), ticket_(ticket) {}
    SessionPool& pool_;
    uint64_t ticket_;
    Session* session_ = nullptr;
    bool waiting_ = true;
  };

  // A place, or nullptr when every session is busy and the queue is full.
  std::unique_ptr<Place> try_enter();

  int parallel() const { return int(sessions_.size()); }
  int queue_capacity() const { return queue_capacity_; }
  int waiting() const;
  int running() const;
  const Session& first_session() const { return *sessions_.front(); }

 private:
  std::vector<std::unique_ptr<Session>> sessions_;
  int queue_capacity_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::vector<Session*> free_;
  std::set<uint64_t> waiting_tickets_;  // ordered, so the oldest waiter is served first
  uint64_t next_ticket_ = 0;
};

}  // namespace taihri::app
