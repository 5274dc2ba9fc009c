// A one-line progress bar on a terminal; silent when stderr is not a terminal.
#pragma once

#include <cstddef>
#include <string>

namespace taihri::app {

class ProgressBar {
 public:
  explicit ProgressBar(std::string label);
  void update(size_t done, size_t total);
  // A stream of unknown length (total 0) or a known one, with its rate (a video's frames per
  // second).
  void update_rate(size_t done, size_t total, double per_second, const char* unit);
  void finish();

 private:
  std::string label_;
  bool tty_;
  int last_percent_ = -1;
};

}  // namespace taihri::app
