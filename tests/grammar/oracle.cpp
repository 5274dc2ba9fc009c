#include "oracle.h"

#include <algorithm>
#include <regex>

namespace taihri::grammar::test {

namespace {

std::string joint_lexeme(int j) { return wrapped("<|", kJointNames[size_t(j)], "|>"); }

using Next = std::function<bool(size_t)>;
using NextBin = std::function<bool(size_t, int)>;

// Continuation-passing matcher: each rule calls `next` with the position after it. Running out
// of input inside a rule means the input is a prefix of what the rule accepts (the language
// has no dead ends under the rules checked here), so it answers true.
class Matcher {
 public:
  Matcher(const std::vector<Unit>& units, const Request& request,
          const std::set<std::string>& atomic, const std::string& end)
      : u_(units), request_(request), atomic_(atomic), end_(end) {}

  bool answer() const {
    bool ok = false;
    if (request_.box != BoxMode::kOff) {
      ok = lit(0, "<|box_start|>", [&](size_t p) { return box(p); });
    }
    if (request_.box != BoxMode::kOn) {
      ok = ok || lit(0, "<|kpt2d_start|>", [&](size_t p) {
             return lit(p, " ", [&](size_t q) { return entries2(q, {}); });
           });
    }
    return ok;
  }

 private:
  bool at_end(size_t p) const { return p == u_.size(); }

  bool lit(size_t p, const std::string& text, const Next& next) const {
    if (atomic_.count(text)) {
      if (at_end(p)) return true;
      if (!u_[p].added || u_[p].content != text) return false;
      return next(p + 1);
    }
    for (size_t i = 0; i < text.size(); ++i) {
      if (at_end(p + i)) return true;
      if (u_[p + i].added || u_[p + i].byte != text[i]) return false;
    }
    return next(p + text.size());
  }

  static std::optional<int> canonical_number(const std::string& digits) {
    if (digits.empty() || digits.size() > 3 || (digits.size() > 1 && digits[0] == '0')) {
      return std::nullopt;
    }
    return std::stoi(digits);
  }

  bool bin(size_t p, int lower, const NextBin& next) const {
    if (at_end(p)) return true;
    if (atomic_.count("<0>")) {
      const Unit& unit = u_[p];
      if (!unit.added || unit.content.size() < 3 || unit.content.front() != '<' ||
          unit.content.back() != '>') {
        return false;
      }
      const auto v = canonical_number(unit.content.substr(1, unit.content.size() - 2));
      if (!v || *v < lower) return false;
      return next(p + 1, *v);
    }
    if (u_[p].added || u_[p].byte != '<') return false;
    ++p;
    std::string digits;
    while (!at_end(p) && !u_[p].added && u_[p].byte >= '0' && u_[p].byte <= '9') {
      digits.push_back(u_[p].byte);
      ++p;
    }
    if (at_end(p)) {
      for (int v = lower; v <= 999; ++v) {
        if (std::to_string(v).rfind(digits, 0) == 0) return true;
      }
      return false;
    }
    const auto v = canonical_number(digits);
    if (!v || *v < lower || u_[p].added || u_[p].byte != '>') return false;
    return next(p + 1, *v);
  }

  bool box(size_t p) const {
    return bin(p, 0, [&](size_t p1, int x0) {
      return bin(p1, 0, [&](size_t p2, int y0) {
        return bin(p2, x0, [&](size_t p3, int) {
          return bin(p3, y0, [&](size_t p4, int) {
            return lit(p4, "<|box_end|>", [&](size_t p5) {
              return lit(p5, " ", [&](size_t p6) {
                return lit(p6, "<|kpt2d_start|>", [&](size_t p7) {
                  return lit(p7, " ", [&](size_t p8) { return entries2(p8, {}); });
                });
              });
            });
          });
        });
      });
    });
  }

  // Joints the request still allows in 2D, and whether the section may end.
  std::vector<int> next_joints(const std::vector<int>& used, bool& may_end) const {
    std::vector<int> out;
    const auto is_used = [&](int j) { return std::find(used.begin(), used.end(), j) != used.end(); };
    if (request_.joints.empty()) {
      for (int j = 0; j < kJointCount; ++j) {
        if (!is_used(j)) out.push_back(j);
      }
      may_end = !used.empty();
    } else if (request_.any_order) {
      for (int j : request_.joints) {
        if (!is_used(j)) out.push_back(j);
      }
      may_end = out.empty();
    } else {
      if (used.size() < request_.joints.size()) out.push_back(request_.joints[used.size()]);
      may_end = out.empty();
    }
    return out;
  }

  bool bins(size_t p, int count, const Next& next) const {
    return bin(p, 0, [&](size_t q, int) {
      if (count == 1) return next(q);
      return lit(q, ", ", [&](size_t r) { return bins(r, count - 1, next); });
    });
  }

  bool entries2(size_t p, const std::vector<int>& used) const {
    bool may_end = false;
    for (int j : next_joints(used, may_end)) {
      const bool ok = lit(p, joint_lexeme(j), [&](size_t q) {
        return lit(q, " ", [&](size_t r) {
          return bins(r, 2, [&](size_t s) {
            return lit(s, " ", [&](size_t e) {
              std::vector<int> more = used;
              more.push_back(j);
              return entries2(e, more);
            });
          });
        });
      });
      if (ok) return true;
    }
    if (!may_end) return false;
    return lit(p, "<|kpt2d_end|>", [&](size_t q) {
      return lit(q, " ", [&](size_t r) {
        return lit(r, "<|kpt3d_start|>", [&](size_t s) {
          return lit(s, " ", [&](size_t e) { return entries3(e, used, 0); });
        });
      });
    });
  }

  bool entries3(size_t p, const std::vector<int>& joints, size_t k) const {
    if (k == joints.size()) {
      return lit(p, "<|kpt3d_end|>", [&](size_t q) {
        return lit(q, end_, [&](size_t r) { return at_end(r); });
      });
    }
    return lit(p, joint_lexeme(joints[k]), [&](size_t q) {
      return lit(q, " ", [&](size_t r) {
        return bins(r, 3, [&](size_t s) {
          return lit(s, " ", [&](size_t e) { return entries3(e, joints, k + 1); });
        });
      });
    });
  }

  const std::vector<Unit>& u_;
  const Request& request_;
  const std::set<std::string>& atomic_;
  const std::string& end_;
};

}  // namespace

std::string wrapped(std::string_view open, std::string_view inner, std::string_view close) {
  std::string text;
  text.reserve(open.size() + inner.size() + close.size());
  text.append(open).append(inner).append(close);
  return text;
}

std::optional<std::vector<Unit>> units_of(const Vocabulary& v, const std::vector<int32_t>& ids) {
  std::vector<Unit> units;
  for (int32_t id : ids) {
    if (id < 0 || id >= int32_t(v.bytes.size()) || v.kinds[size_t(id)] == TokenKind::kUndefined) {
      return std::nullopt;
    }
    const std::string& text = v.bytes[size_t(id)];
    if (v.kinds[size_t(id)] == TokenKind::kOrdinary) {
      for (char c : text) units.push_back(Unit{false, c, {}});
    } else {
      units.push_back(Unit{true, 0, text});
    }
  }
  return units;
}

bool is_valid_prefix(const std::vector<Unit>& units, const Request& request,
                     const std::set<std::string>& atomic, const std::string& end_token) {
  return Matcher(units, request, atomic, end_token).answer();
}

std::set<std::string> atomic_lexemes(const Vocabulary& v, const std::string& end_token) {
  std::set<std::string> lexemes = {"<|box_start|>",   "<|box_end|>",     "<|kpt2d_start|>",
                                   "<|kpt2d_end|>",   "<|kpt3d_start|>", "<|kpt3d_end|>",
                                   end_token};
  for (int j = 0; j < kJointCount; ++j) lexemes.insert(joint_lexeme(j));
  for (int n = 0; n < 1000; ++n) lexemes.insert(wrapped("<", std::to_string(n), ">"));
  std::set<std::string> atomic;
  for (size_t id = 0; id < v.bytes.size(); ++id) {
    if ((v.kinds[id] == TokenKind::kAdded || v.kinds[id] == TokenKind::kSpecial) &&
        lexemes.count(v.bytes[id])) {
      atomic.insert(v.bytes[id]);
    }
  }
  return atomic;
}

Checked check_answer(const std::string& text, const Request& request, const std::string& end_token) {
  Answer a;
  const auto number = [](const std::string& s) -> std::optional<int> {
    if (s.empty() || s.size() > 3) return std::nullopt;
    return std::stoi(s);
  };
  // TAIHRI's reading: markers, <|name|> or <name>, optional commas, any whitespace.
  static const std::regex box_re(R"(<\|box_start\|>\s*<(\d+)>\s*<(\d+)>\s*<(\d+)>\s*<(\d+)>\s*<\|box_end\|>)");
  static const std::regex section2_re(R"(<\|kpt2d_start\|>([\s\S]*?)<\|kpt2d_end\|>)");
  static const std::regex section3_re(R"(<\|kpt3d_start\|>([\s\S]*?)<\|kpt3d_end\|>)");
  static const std::regex entry2_re(R"(<\|?([A-Za-z][A-Za-z_0-9]*)\|?>\s*<(\d+)>\s*,?\s*<(\d+)>)");
  static const std::regex entry3_re(
      R"(<\|?([A-Za-z][A-Za-z_0-9]*)\|?>\s*<(\d+)>\s*,?\s*<(\d+)>\s*,?\s*<(\d+)>)");
  std::smatch m;
  if (std::regex_search(text, m, box_re)) {
    std::array<int, 4> box{};
    for (int i = 0; i < 4; ++i) {
      const auto v = number(m[i + 1].str());
      if (!v) return {std::nullopt, "box bin out of range"};
      box[size_t(i)] = *v;
    }
    a.box = box;
  }
  if (!std::regex_search(text, m, section2_re)) return {std::nullopt, "no 2D section"};
  const std::string body2 = m[1].str();
  for (auto it = std::sregex_iterator(body2.begin(), body2.end(), entry2_re); it != std::sregex_iterator(); ++it) {
    const auto j = find_joint((*it)[1].str());
    const auto x = number((*it)[2].str()), y = number((*it)[3].str());
    if (!j || !x || !y) return {std::nullopt, "bad 2D entry " + (*it)[0].str()};
    a.joints2.push_back(*j);
    a.bins2.push_back({*x, *y});
  }
  if (!std::regex_search(text, m, section3_re)) return {std::nullopt, "no 3D section"};
  const std::string body3 = m[1].str();
  for (auto it = std::sregex_iterator(body3.begin(), body3.end(), entry3_re); it != std::sregex_iterator(); ++it) {
    const auto j = find_joint((*it)[1].str());
    const auto x = number((*it)[2].str()), y = number((*it)[3].str()), z = number((*it)[4].str());
    if (!j || !x || !y || !z) return {std::nullopt, "bad 3D entry " + (*it)[0].str()};
    a.joints3.push_back(*j);
    a.bins3.push_back({*x, *y, *z});
  }

  // Stricter: the text is exactly the canonical spelling of what was read.
  std::string canonical;
  const auto bin = [](int v) { return wrapped("<", std::to_string(v), ">"); };
  if (a.box) {
    canonical += "<|box_start|>";
    for (int v : *a.box) canonical += bin(v);
    canonical += "<|box_end|> ";
  }
  canonical += "<|kpt2d_start|> ";
  for (size_t i = 0; i < a.joints2.size(); ++i) {
    canonical += joint_lexeme(a.joints2[i]) + " " + bin(a.bins2[i][0]) + ", " + bin(a.bins2[i][1]) + " ";
  }
  canonical += "<|kpt2d_end|> <|kpt3d_start|> ";
  for (size_t i = 0; i < a.joints3.size(); ++i) {
    canonical += joint_lexeme(a.joints3[i]) + " " + bin(a.bins3[i][0]) + ", " + bin(a.bins3[i][1]) +
                 ", " + bin(a.bins3[i][2]) + " ";
  }
  canonical += "<|kpt3d_end|>" + end_token;
  if (canonical != text) return {std::nullopt, "not canonical: " + text};
  if (a.joints2.empty() || a.joints2.size() > size_t(kJointCount)) return {std::nullopt, "joint count"};
  if (a.joints2 != a.joints3) return {std::nullopt, "3D joints differ from 2D joints"};
  std::set<int> distinct(a.joints2.begin(), a.joints2.end());
  if (distinct.size() != a.joints2.size()) return {std::nullopt, "a joint is repeated"};
  if (a.box && ((*a.box)[0] > (*a.box)[2] || (*a.box)[1] > (*a.box)[3])) {
    return {std::nullopt, "box corners out of order"};
  }
  if (request.box == BoxMode::kOn && !a.box) return {std::nullopt, "box missing"};
  if (request.box == BoxMode::kOff && a.box) return {std::nullopt, "box not allowed"};
  if (!request.joints.empty()) {
    if (request.any_order) {
      if (distinct != std::set<int>(request.joints.begin(), request.joints.end())) {
        return {std::nullopt, "joints differ from the request"};
      }
    } else if (a.joints2 != request.joints) {
      return {std::nullopt, "joints differ from the requested order"};
    }
  }
  return {a, {}};
}

}  // namespace taihri::grammar::test
