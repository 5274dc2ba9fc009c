#include "apps/serve/session_pool.h"

#include "taihri/error.h"

namespace taihri::app {

SessionPool::SessionPool(const std::string& model_path, const SessionOptions& options, int parallel, int queue_capacity)
    : queue_capacity_(queue_capacity) {
  if (parallel < 1) throw Error("--parallel must be at least 1");
  if (queue_capacity < 0) throw Error("--queue must not be negative");
  for (int i = 0; i < parallel; ++i) {
    sessions_.push_back(Session::open(model_path, options));
    free_.push_back(sessions_.back().get());
  }
}

std::unique_ptr<SessionPool::Place> SessionPool::try_enter() {
  std::lock_guard lock(mutex_);
  // Waiters beyond the free sessions are the ones that really queue.
  size_t queued_after_entering = waiting_tickets_.size() + 1;
  if (queued_after_entering > free_.size() + size_t(queue_capacity_)) return nullptr;
  uint64_t ticket = next_ticket_++;
  waiting_tickets_.insert(ticket);
  return std::unique_ptr<Place>(new Place(*this, ticket));
}

Session* SessionPool::Place::wait_for_session(Clock::time_point deadline) {
  std::unique_lock lock(pool_.mutex_);
  bool granted = pool_.changed_.wait_until(lock, deadline, [&] {
    return !pool_.free_.empty() && *pool_.waiting_tickets_.begin() == ticket_;
  });
  pool_.waiting_tickets_.erase(ticket_);
  waiting_ = false;
  if (!granted || Clock::now() >= deadline) {
    // The next waiter may be the oldest now.
    pool_.changed_.notify_all();
    return nullptr;
  }
  session_ = pool_.free_.back();
  pool_.free_.pop_back();
  return session_;
}

SessionPool::Place::~Place() {
  std::lock_guard lock(pool_.mutex_);
  if (waiting_) pool_.waiting_tickets_.erase(ticket_);
  if (session_) pool_.free_.push_back(session_);
  pool_.changed_.notify_all();
}

int SessionPool::waiting() const {
  std::lock_guard lock(mutex_);
  return int(waiting_tickets_.size());
}

int SessionPool::running() const {
  std::lock_guard lock(mutex_);
  return int(sessions_.size() - free_.size());
}

}  // namespace taihri::app
