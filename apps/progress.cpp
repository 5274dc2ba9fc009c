#include "apps/progress.h"

#include <unistd.h>

#include <cstdio>

namespace taihri::app {

ProgressBar::ProgressBar(std::string label) : label_(std::move(label)), tty_(isatty(2)) {}

void ProgressBar::update(size_t done, size_t total) {
  if (!tty_ || total == 0) return;
  int percent = int(done * 100 / total);
  if (percent == last_percent_) return;
  last_percent_ = percent;
  const int width = 40;
  int filled = percent * width / 100;
  std::fprintf(stderr, "\r%s [%.*s%*s] %3d%% (%zu/%zu)", label_.c_str(), filled,
               "########################################", width - filled, "", percent, done, total);
  std::fflush(stderr);
}

void ProgressBar::update_rate(size_t done, size_t total, double per_second, const char* unit) {
  if (!tty_) return;
  last_percent_ = total ? int(done * 100 / total) : 0;
  if (total) {
    std::fprintf(stderr, "\r%s %zu/%zu (%3d%%), %.2f %s/s   ", label_.c_str(), done, total, last_percent_, per_second, unit);
  } else {
    std::fprintf(stderr, "\r%s %zu, %.2f %s/s   ", label_.c_str(), done, per_second, unit);
  }
  std::fflush(stderr);
}

void ProgressBar::finish() {
  if (tty_ && last_percent_ >= 0) std::fprintf(stderr, "\n");
}

}  // namespace taihri::app
