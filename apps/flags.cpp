#include "apps/flags.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>

#include "taihri/error.h"

namespace taihri::app {

Flags::Flags(const std::vector<std::string>& args, const std::set<std::string>& valued,
             const std::set<std::string>& switches, const std::set<std::string>& repeatable) {
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.size() < 3 || a.rfind("--", 0) != 0) {
      positionals_.push_back(a);
      continue;
    }
    std::string name = a.substr(2);
    std::optional<std::string> inline_value;
    if (auto eq = name.find('='); eq != std::string::npos) {
      inline_value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (switches.count(name)) {
      if (inline_value) throw Error("flag --" + name + " takes no value");
      switches_set_.insert(name);
    } else if (valued.count(name)) {
      if (values_.count(name) && !repeatable.count(name)) throw Error("flag --" + name + " is given twice");
      if (!inline_value && i + 1 >= args.size()) throw Error("flag --" + name + " needs a value");
      values_[name] = inline_value ? *inline_value : args[++i];
      given_.emplace_back(name, values_[name]);
    } else {
      throw Error("unknown flag --" + name);
    }
  }
}

std::vector<std::pair<std::string, std::string>> Flags::in_order(const std::set<std::string>& names) const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& given : given_) {
    if (names.count(given.first)) out.push_back(given);
  }
  return out;
}

bool Flags::has(const std::string& name) const {
  return switches_set_.count(name) || values_.count(name);
}

std::optional<std::string> Flags::get(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

std::string Flags::get_or(const std::string& name, const std::string& fallback) const {
  auto v = get(name);
  return v ? *v : fallback;
}

std::string Flags::require(const std::string& name) const {
  auto v = get(name);
  if (!v) throw Error("missing required flag --" + name);
  return *v;
}

double Flags::get_double(const std::string& name, double fallback) const {
  auto v = get(name);
  return v ? parse_double(name, *v) : fallback;
}

long long Flags::get_int(const std::string& name, long long fallback) const {
  auto v = get(name);
  return v ? parse_int(name, *v) : fallback;
}

double parse_double(const std::string& flag, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
    throw Error("flag --" + flag + ": '" + text + "' is not a finite number");
  }
  return v;
}

long long parse_int(const std::string& flag, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  long long v = std::strtoll(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno == ERANGE) {
    throw Error("flag --" + flag + ": '" + text + "' is not an integer");
  }
  return v;
}

}  // namespace taihri::app
