// The one exception type of taihri: every user-facing failure (bad file, bad flag, bad input)
// throws it with a message that names the problem; the CLI prints it on one line and exits 1.
#pragma once

#include <stdexcept>
#include <string>

namespace taihri {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace taihri
