#include "apps/serve/deadline_stream.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace taihri::app {

namespace {

// Waits for `events` on the socket for at most `timeout`; false on timeout or error.
bool wait_for(int socket, short events, std::chrono::milliseconds timeout) {
  pollfd fd{socket, events, 0};
  for (;;) {
    int ready = ::poll(&fd, 1, int(std::max<int64_t>(0, timeout.count())));
    if (ready >= 0) return ready > 0;
    if (errno != EINTR) return false;
  }
}

void numeric_address(const sockaddr_storage& address, socklen_t length, std::string& ip, int& port) {
  char host[NI_MAXHOST];
  char service[NI_MAXSERV];
  if (::getnameinfo(reinterpret_cast<const sockaddr*>(&address), length, host, sizeof host, service,
                    sizeof service, NI_NUMERICHOST | NI_NUMERICSERV) == 0) {
    ip = host;
    port = std::atoi(service);
  }
}

}  // namespace

DeadlineStream::DeadlineStream(int socket, Clock::time_point read_deadline, std::chrono::milliseconds write_timeout)
    : socket_(socket), read_deadline_(read_deadline), write_timeout_(write_timeout) {}

bool DeadlineStream::wait_readable() const {
  auto left = std::chrono::ceil<std::chrono::milliseconds>(read_deadline_ - Clock::now());
  if (left.count() <= 0 || !wait_for(socket_, POLLIN, left)) {
    if (Clock::now() >= read_deadline_) deadline_passed_ = true;
    return false;
  }
  return true;
}

bool DeadlineStream::is_readable() const { return buffered_begin_ < buffered_end_ || wait_readable(); }

bool DeadlineStream::is_writable() const { return wait_for(socket_, POLLOUT, write_timeout_); }

ssize_t DeadlineStream::read(char* data, size_t size) {
  if (buffered_begin_ == buffered_end_) {
    if (!wait_readable()) return -1;
    ssize_t got;
    do {
      got = ::recv(socket_, buffer_.data(), buffer_.size(), 0);
    } while (got < 0 && errno == EINTR);
    if (got <= 0) return got;
    buffered_begin_ = 0;
    buffered_end_ = size_t(got);
  }
  size_t n = std::min(size, buffered_end_ - buffered_begin_);
  std::memcpy(data, buffer_.data() + buffered_begin_, n);
  buffered_begin_ += n;
  return ssize_t(n);
}

ssize_t DeadlineStream::write(const char* data, size_t size) {
  if (!is_writable()) return -1;
  ssize_t sent;
  do {
    // MSG_NOSIGNAL: a client that went away must cost an error here, not a SIGPIPE.
    sent = ::send(socket_, data, size, MSG_NOSIGNAL);
  } while (sent < 0 && errno == EINTR);
  return sent;
}

void DeadlineStream::get_remote_ip_and_port(std::string& ip, int& port) const {
  sockaddr_storage address{};
  socklen_t length = sizeof address;
  if (::getpeername(socket_, reinterpret_cast<sockaddr*>(&address), &length) == 0) numeric_address(address, length, ip, port);
}

void DeadlineStream::get_local_ip_and_port(std::string& ip, int& port) const {
  sockaddr_storage address{};
  socklen_t length = sizeof address;
  if (::getsockname(socket_, reinterpret_cast<sockaddr*>(&address), &length) == 0) numeric_address(address, length, ip, port);
}

}  // namespace taihri::app
