// The command line of the subcommands: each declares its flags once (a CommandSpec), and the same
// table parses `--name value`, `--name=value`, `-m value`, switches and positionals, and prints
// `taihri CMD --help`. Unknown flags are errors, so a typo never runs with a silent default.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "taihri/error.h"

namespace taihri::app {

// A mistake in the command line itself (an unknown flag, a missing value, a stray argument):
// main() prints it with a pointer to --help and exits 2, where other errors exit 1.
class UsageError : public Error {
 public:
  using Error::Error;
};

struct FlagSpec {
  std::string name;        // "model" for --model
  std::string value;       // what the value is ("FILE", "N", "PX"); empty for a switch
  std::string help;        // meaning, default and unit; each '\n' starts a continuation line
  bool repeatable = false; // may be given several times (Flags::all); any other flag twice is an error
  char short_name = 0;     // 'm' for -m
};

struct CommandSpec {
  std::string synopsis;                  // the usage after "taihri NAME": a line per form, continued by
                                         // lines that start with four spaces
  std::vector<FlagSpec> flags;
  std::vector<std::string> positionals;  // the positional arguments' names, in order
  size_t required_positionals = 0;       // how many of them must be given
  std::string notes;                     // printed after the flags
};

// The flags every command that runs the model shares (run, serve, bench).
std::vector<FlagSpec> session_flag_specs();
// The camera of a frame: --fx/--fy/--cx/--cy or --camera-info (run, parse, bench).
std::vector<FlagSpec> camera_flag_specs();
// `flags` followed by `more`.
std::vector<FlagSpec> with_flags(std::vector<FlagSpec> flags, const std::vector<FlagSpec>& more);

// `taihri NAME --help`: the usage, the summary, a line per flag and the notes.
std::string command_help(const std::string& name, const std::string& summary, const CommandSpec& spec);

class Flags {
 public:
  // Throws UsageError for a flag the spec lacks, a repeated non-repeatable flag, a missing value
  // or the wrong number of positionals (unless --help or -h is given).
  Flags(const std::vector<std::string>& args, const CommandSpec& spec);

  bool help() const { return help_; }
  bool has(const std::string& name) const;
  std::optional<std::string> get(const std::string& name) const;
  std::string get_or(const std::string& name, const std::string& fallback) const;
  std::string require(const std::string& name) const;  // UsageError when absent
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
  bool help_ = false;
};

// Writes `text` to the file an output flag names; "-" is standard output. Throws taihri::Error
// naming the file when it cannot be written.
void write_output(const std::string& path, const std::string& text);

double parse_double(const std::string& flag, const std::string& text);
long long parse_int(const std::string& flag, const std::string& text);

}  // namespace taihri::app
