// The byte stream of one accepted connection, handed to cpp-httplib's request parser. It differs
// from httplib's own socket stream in one way: reading has a deadline for the whole request, not
// only per read, so a client that trickles its headers a byte at a time (slowloris) is cut when
// the deadline passes instead of holding a server thread for as long as it likes.
#pragma once

#include <array>
#include <chrono>
#include <string>

#include <httplib.h>

namespace taihri::app {

class DeadlineStream : public httplib::Stream {
 public:
  using Clock = std::chrono::steady_clock;

  // Does not own `socket`. Each write may wait up to `write_timeout` for the client to take data.
  DeadlineStream(int socket, Clock::time_point read_deadline, std::chrono::milliseconds write_timeout);

  bool is_readable() const override;
  bool is_writable() const override;
  ssize_t read(char* data, size_t size) override;
  ssize_t write(const char* data, size_t size) override;
  void get_remote_ip_and_port(std::string& ip, int& port) const override;
  void get_local_ip_and_port(std::string& ip, int& port) const override;
  ::socket_t socket() const override { return socket_; }

  Clock::time_point read_deadline() const { return read_deadline_; }
  // Whether a read gave up because the deadline passed (the connection was cut, not answered).
  bool deadline_passed() const { return deadline_passed_; }

 private:
  bool wait_readable() const;

  int socket_;
  Clock::time_point read_deadline_;
  std::chrono::milliseconds write_timeout_;
  mutable bool deadline_passed_ = false;
  // httplib reads the request line and headers one byte at a time; a buffer saves a system call
  // per byte.
  std::array<char, 4096> buffer_{};
  size_t buffered_begin_ = 0, buffered_end_ = 0;
};

}  // namespace taihri::app
