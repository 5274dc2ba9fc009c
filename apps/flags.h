// Minimal flag parsing shared by the subcommands: `--name value`, `--name=value`, `--switch`,
// positionals. Unknown flags are errors, so a typo never runs with a silent default.
#pragma once

#include <map>
#include <utility>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace taihri::app {

class Flags {
 public:
  // `valued` are flags that take a value, `switches` flags that do not; a flag in `repeatable`
  // may be given several times (get() then returns the last, all() every one). Any other flag
  // given twice is an error rather than a silent override.
  Flags(const std::vector<std::string>& args, const std::set<std::string>& valued,
        const std::set<std::string>& switches, const std::set<std::string>& repeatable = {});

  bool has(const std::string& name) const;
  std::optional<std::string> get(const std::string& name) const;
  std::string get_or(const std::string& name, const std::string& fallback) const;
  std::string require(const std::string& name) const;
  double get_double(const std::string& name, double fallback) const;
  long long get_int(const std::string& name, long long fallback) const;
  const std::vector<std::string>& positionals() const { return positionals_; }
  // The values of the named flags in the order given, as (name, value).
  std::vector<std::pair<std::string, std::string>> in_order(const std::set<std::string>& names) const;

 private:
  std::map<std::string, std::string> values_;
  std::vector<std::pair<std::string, std::string>> given_;
  std::set<std::string> switches_set_;
  std::vector<std::string> positionals_;
};

double parse_double(const std::string& flag, const std::string& text);
long long parse_int(const std::string& flag, const std::string& text);

}  // namespace taihri::app
