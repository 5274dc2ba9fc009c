#include "apps/flags.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace taihri::app {

std::vector<FlagSpec> session_flag_specs() {
  return {
      {"threads", "N", "kernel threads (default 0: one per physical core)", false, 't'},
      {"kv-cache", "f32|f16", "the text decoder's key/value cache type (default f32; f16 halves its memory)"},
      {"verbose", "", "print the model, kernel and grammar summary on standard error when the model loads"},
  };
}

std::vector<FlagSpec> camera_flag_specs() {
  return {
      {"fx", "PX", "focal length along x, in pixels of the image given"},
      {"fy", "PX", "focal length along y, in pixels (default: --fx)"},
      {"cx", "PX", "principal point x, in pixels from the left edge (must lie inside the image)"},
      {"cy", "PX", "principal point y, in pixels from the top edge (must lie inside the image)"},
      {"camera-info", "FILE",
       "a calibration file instead of --fx/--fy/--cx/--cy: JSON {fx, fy, cx, cy[, width, height]},\n"
       "OpenCV YAML/XML or ROS camera_info YAML; scaled to the image's size (docs/frames.md)"},
  };
}

std::vector<FlagSpec> with_flags(std::vector<FlagSpec> flags, const std::vector<FlagSpec>& more) {
  flags.insert(flags.end(), more.begin(), more.end());
  return flags;
}

std::string command_help(const std::string& name, const std::string& summary, const CommandSpec& spec) {
  std::ostringstream out;
  // A synopsis line that starts with spaces continues the form above it; any other starts a form.
  const std::string lead = "usage: taihri " + name + " ";
  std::istringstream forms(spec.synopsis);
  std::string line;
  bool first = true;
  if (spec.synopsis.empty()) out << "usage: taihri " << name << "\n";
  while (std::getline(forms, line)) {
    if (line.rfind("    ", 0) == 0) {
      out << std::string(lead.size(), ' ') << line.substr(4) << "\n";
    } else {
      out << (first ? lead : "       taihri " + name + " ") << line << "\n";
      first = false;
    }
  }
  out << "\n" << summary << "\n";
  std::vector<FlagSpec> flags = spec.flags;
  flags.push_back({"help", "", "print this help on standard output and exit", false, 'h'});
  out << "\nflags:\n";
  constexpr size_t kHelpColumn = 30;
  for (const FlagSpec& f : flags) {
    std::string left = std::string("  ") + (f.short_name ? std::string("-") + f.short_name + ", " : "    ") +
                       "--" + f.name + (f.value.empty() ? "" : " " + f.value);
    std::istringstream lines(f.help + (f.repeatable ? "\n(may be given several times)" : ""));
    std::string line;
    bool first_line = true;
    while (std::getline(lines, line)) {
      if (first_line) {
        if (left.size() + 1 >= kHelpColumn) {
          out << left << "\n" << std::string(kHelpColumn, ' ');
        } else {
          out << left << std::string(kHelpColumn - left.size(), ' ');
        }
        first_line = false;
      } else {
        out << std::string(kHelpColumn, ' ');
      }
      out << line << "\n";
    }
  }
  if (!spec.notes.empty()) out << "\n" << spec.notes;
  return out.str();
}

Flags::Flags(const std::vector<std::string>& args, const CommandSpec& spec) {
  auto find_long = [&](const std::string& name) -> const FlagSpec* {
    for (const auto& f : spec.flags) {
      if (f.name == name) return &f;
    }
    return nullptr;
  };
  auto find_short = [&](char c) -> const FlagSpec* {
    for (const auto& f : spec.flags) {
      if (f.short_name == c) return &f;
    }
    return nullptr;
  };
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      help_ = true;
      continue;
    }
    const FlagSpec* flag = nullptr;
    std::optional<std::string> inline_value;
    std::string shown = a;
    if (a.size() >= 3 && a.rfind("--", 0) == 0) {
      std::string name = a.substr(2);
      if (auto eq = name.find('='); eq != std::string::npos) {
        inline_value = name.substr(eq + 1);
        name = name.substr(0, eq);
      }
      shown = "--" + name;
      flag = find_long(name);
      if (!flag) throw UsageError("unknown flag " + shown);
    } else if (a.size() == 2 && a[0] == '-' && a[1] != '-') {
      flag = find_short(a[1]);
      if (!flag) throw UsageError("unknown flag " + a);
    } else {
      positionals_.push_back(a);
      continue;
    }
    const std::string& name = flag->name;
    if (flag->value.empty()) {
      if (inline_value) throw UsageError("flag " + shown + " takes no value");
      switches_set_.insert(name);
      continue;
    }
    if (values_.count(name) && !flag->repeatable) throw UsageError("flag --" + name + " is given twice");
    if (!inline_value && i + 1 >= args.size()) throw UsageError("flag " + shown + " needs a value (" + flag->value + ")");
    values_[name] = inline_value ? *inline_value : args[++i];
    given_.emplace_back(name, values_[name]);
  }
  if (help_) return;
  if (positionals_.size() > spec.positionals.size()) {
    throw UsageError("unexpected argument '" + positionals_[spec.positionals.size()] + "'");
  }
  if (positionals_.size() < spec.required_positionals) {
    throw UsageError("missing argument <" + spec.positionals[positionals_.size()] + ">");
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
  if (!v) throw UsageError("missing required flag --" + name);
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

void write_output(const std::string& path, const std::string& text) {
  if (path == "-") {
    if (std::fwrite(text.data(), 1, text.size(), stdout) != text.size() || std::fflush(stdout) != 0) {
      throw Error("cannot write to standard output");
    }
    return;
  }
  std::ofstream out(path, std::ios::binary);
  if (!(out << text) || !out.flush()) throw Error("cannot write '" + path + "'");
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
