#include "taihri/keypoints.h"

#include <cctype>
#include <map>
#include <set>

#include "taihri/error.h"

namespace taihri {

std::optional<int> find_joint(std::string_view name) {
  for (int j = 0; j < kJointCount; ++j) {
    if (kJointNames[static_cast<size_t>(j)] == name) return j;
  }
  return std::nullopt;
}

int joint_index(std::string_view name) {
  if (auto j = find_joint(name)) return *j;
  std::string known;
  for (std::string_view n : kJointNames) {
    if (!known.empty()) known += ", ";
    known += n;
  }
  throw Error("unknown joint '" + std::string(name) + "' (known: " + known + ")");
}

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

const char kPromptHead[] = "Can you provide the 2D and 3D coordinates of the following keypoints "
                           "of the person: ";

}  // namespace

std::vector<int> parse_joint_list(std::string_view list) {
  if (trim(list).empty()) throw Error("the joint list is empty");
  std::vector<int> joints;
  std::set<int> seen;
  size_t start = 0;
  while (true) {
    const size_t comma = list.find(',', start);
    const std::string_view item =
        trim(list.substr(start, comma == std::string_view::npos ? std::string_view::npos
                                                                : comma - start));
    if (item.empty()) throw Error("the joint list '" + std::string(list) + "' has an empty item");
    const int joint = joint_index(item);
    if (!seen.insert(joint).second) {
      throw Error("joint '" + std::string(item) + "' is listed twice");
    }
    joints.push_back(joint);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return joints;
}

std::string keypoint_prompt(std::span<const int> joints) {
  if (joints.empty()) throw Error("a keypoint prompt needs at least one joint");
  std::string prompt = kPromptHead;
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i] < 0 || joints[i] >= kJointCount) {
      throw Error("joint id " + std::to_string(joints[i]) + " is not 0..21");
    }
    if (i) prompt += ", ";
    prompt += kJointNames[static_cast<size_t>(joints[i])];
  }
  return prompt + "?";
}

std::optional<std::vector<int>> joints_from_prompt(std::string_view prompt) {
  prompt = trim(prompt);
  const std::string_view head = kPromptHead;
  if (prompt.substr(0, head.size()) != head || prompt.size() <= head.size() ||
      prompt.back() != '?') {
    return std::nullopt;
  }
  return parse_joint_list(prompt.substr(head.size(), prompt.size() - head.size() - 1));
}

namespace {

enum class LexKind { kMarker, kBin, kJoint, kUnknownTag, kComma, kStray };

struct Lexeme {
  LexKind kind;
  std::string_view text;
  int value = 0;  // bin value (kBinOverflow when too large) or joint id
};

constexpr int kBinOverflow = 1 << 30;

bool is_name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
}

const std::set<std::string_view> kMarkers = {
    "box_start", "box_end", "kpt2d_start", "kpt2d_end", "kpt3d_start", "kpt3d_end",
    "im_end",    "endoftext"};

// Splits the answer into tags (`<...>`), commas and runs of other non-space characters.
std::vector<Lexeme> lex(std::string_view text) {
  std::vector<Lexeme> out;
  size_t i = 0;
  while (i < text.size()) {
    const char c = text[i];
    if (std::isspace(static_cast<unsigned char>(c))) {
      ++i;
      continue;
    }
    if (c == ',') {
      out.push_back({LexKind::kComma, text.substr(i, 1)});
      ++i;
      continue;
    }
    if (c == '<') {
      const size_t close = text.find('>', i + 1);
      if (close != std::string_view::npos) {
        const std::string_view tag = text.substr(i, close - i + 1);
        std::string_view inner = tag.substr(1, tag.size() - 2);
        const bool piped = inner.size() >= 2 && inner.front() == '|' && inner.back() == '|';
        if (piped) inner = inner.substr(1, inner.size() - 2);
        bool all_digits = !inner.empty();
        bool all_name = !inner.empty();
        for (char ch : inner) {
          all_digits = all_digits && std::isdigit(static_cast<unsigned char>(ch));
          all_name = all_name && is_name_char(ch);
        }
        if (all_digits && !piped) {
          // Any value above 999 is invalid; stop there so long digit runs cannot overflow.
          int value = 0;
          for (char ch : inner) value = value > 999 ? value : value * 10 + (ch - '0');
          out.push_back({LexKind::kBin, tag, value > 999 ? kBinOverflow : value});
          i = close + 1;
          continue;
        }
        if (all_name && !all_digits) {
          if (piped && kMarkers.count(inner)) {
            out.push_back({LexKind::kMarker, inner});
          } else if (auto joint = find_joint(inner)) {
            out.push_back({LexKind::kJoint, tag, *joint});
          } else {
            out.push_back({LexKind::kUnknownTag, tag});
          }
          i = close + 1;
          continue;
        }
      }
    }
    // Anything else up to the next space, comma or tag is one stray run.
    size_t end = i + 1;
    while (end < text.size() && !std::isspace(static_cast<unsigned char>(text[end])) &&
           text[end] != ',' && text[end] != '<') {
      ++end;
    }
    out.push_back({LexKind::kStray, text.substr(i, end - i)});
    i = end;
  }
  return out;
}

std::string quote(std::string_view s) {
  constexpr size_t kMax = 40;
  std::string quoted = "'";
  quoted.append(s.substr(0, kMax));
  quoted.append(s.size() > kMax ? "...'" : "'");
  return quoted;
}

class AnswerParser {
 public:
  explicit AnswerParser(std::string_view text) : lexemes_(lex(text)) {}

  ParsedAnswer run() {
    bool saw_2d = false, saw_3d = false;
    while (pos_ < lexemes_.size()) {
      const Lexeme& l = lexemes_[pos_++];
      if (l.kind == LexKind::kMarker && l.text == "box_start") {
        read_box();
      } else if (l.kind == LexKind::kMarker && l.text == "kpt2d_start") {
        saw_2d = true;
        read_section(2);
      } else if (l.kind == LexKind::kMarker && l.text == "kpt3d_start") {
        saw_3d = true;
        read_section(3);
      } else if (l.kind == LexKind::kMarker && (l.text == "im_end" || l.text == "endoftext")) {
        continue;
      } else {
        answer_.problems.push_back({"unexpected_text", "unexpected " + quote(l.text) + " outside the sections"});
      }
    }
    if (!saw_2d) answer_.problems.push_back({"missing_section", "no 2D section (<|kpt2d_start|>)"});
    if (!saw_3d) answer_.problems.push_back({"missing_section", "no 3D section (<|kpt3d_start|>)"});
    for (const ParsedJoint& j : answer_.joints) {
      const std::string name(kJointNames[static_cast<size_t>(j.joint)]);
      if (in_section_[0].count(j.joint) && !in_section_[1].count(j.joint) && saw_3d) {
        answer_.problems.push_back({"one_section_only", name + " is in the 2D section only", name});
      } else if (in_section_[1].count(j.joint) && !in_section_[0].count(j.joint) && saw_2d) {
        answer_.problems.push_back({"one_section_only", name + " is in the 3D section only", name});
      }
    }
    return std::move(answer_);
  }

 private:
  void read_box() {
    std::vector<int> bins;
    bool malformed = false;
    bool closed = false;
    while (pos_ < lexemes_.size()) {
      const Lexeme& l = lexemes_[pos_];
      if (l.kind == LexKind::kMarker) {
        // Any other marker (a section start) ends an unclosed box and is read by the caller.
        closed = l.text == "box_end";
        if (closed) ++pos_;
        break;
      }
      ++pos_;
      if (l.kind == LexKind::kBin) bins.push_back(l.value);
      else if (l.kind != LexKind::kComma) malformed = true;
    }
    if (!closed) malformed = true;
    bool in_range = true;
    for (int b : bins) in_range = in_range && b != kBinOverflow;
    if (malformed || bins.size() != 4 || !in_range) {
      answer_.problems.push_back(
          {"malformed_box", "malformed box (" + std::to_string(bins.size()) + " bins); box ignored"});
      return;
    }
    if (answer_.box_bins) {
      answer_.problems.push_back({"second_box", "second box ignored"});
      return;
    }
    answer_.box_bins = std::array<int, 4>{bins[0], bins[1], bins[2], bins[3]};
  }

  struct Entry {
    std::optional<int> joint;  // nullopt: an unknown name, whose bins are dropped
    std::string_view tag;
    std::vector<int> bins;
    bool malformed = false;
  };

  void read_section(int dims) {
    const std::string_view end_marker = dims == 2 ? "kpt2d_end" : "kpt3d_end";
    const std::string label = dims == 2 ? "2D" : "3D";
    std::optional<Entry> entry;
    bool closed = false;
    while (pos_ < lexemes_.size()) {
      const Lexeme& l = lexemes_[pos_];
      if (l.kind == LexKind::kMarker) {
        if (l.text == end_marker) {
          ++pos_;
          closed = true;
        }
        break;
      }
      ++pos_;
      switch (l.kind) {
        case LexKind::kJoint:
          finish(entry, dims);
          entry = Entry{l.value, l.text, {}, false};
          break;
        case LexKind::kUnknownTag:
          finish(entry, dims);
          answer_.problems.push_back(
              {"unknown_joint", "unknown joint " + quote(l.text) + " in the " + label + " section"});
          entry = Entry{std::nullopt, l.text, {}, false};
          break;
        case LexKind::kBin:
          if (entry) {
            entry->bins.push_back(l.value);
          } else {
            answer_.problems.push_back(
                {"bin_without_joint", "bin " + quote(l.text) + " before any joint in the " + label + " section"});
          }
          break;
        case LexKind::kComma:
          break;
        default:
          if (entry) entry->malformed = true;
          answer_.problems.push_back(
              {"unexpected_text", "unexpected " + quote(l.text) + " in the " + label + " section"});
          break;
      }
    }
    finish(entry, dims);
    if (!closed) answer_.problems.push_back({"section_not_closed", label + " section not closed"});
  }

  void finish(std::optional<Entry>& entry, int dims) {
    if (!entry) return;
    Entry e = std::move(*entry);
    entry.reset();
    if (!e.joint) return;
    const int joint = *e.joint;
    const std::string name(kJointNames[static_cast<size_t>(joint)]);
    const std::string label = dims == 2 ? "2D" : "3D";
    if (!in_section_[dims - 2].insert(joint).second) {
      answer_.problems.push_back({"repeated_joint", name + " repeated in the " + label + " section; first kept", name});
      return;
    }
    ParsedJoint& parsed = joint_slot(joint);
    bool in_range = true;
    for (int b : e.bins) in_range = in_range && b != kBinOverflow;
    if (e.malformed || static_cast<int>(e.bins.size()) != dims || !in_range) {
      answer_.problems.push_back({"malformed_entry",
                                  name + ": malformed " + label + " entry (" + std::to_string(e.bins.size()) + " of " +
                                      std::to_string(dims) + " bins" + (in_range ? "" : ", one above 999") +
                                      (e.malformed ? ", stray text" : "") + "); not visible",
                                  name});
      return;
    }
    if (dims == 2) parsed.bins_2d = std::array<int, 2>{e.bins[0], e.bins[1]};
    else parsed.bins_3d = std::array<int, 3>{e.bins[0], e.bins[1], e.bins[2]};
  }

  ParsedJoint& joint_slot(int joint) {
    auto it = slot_.find(joint);
    if (it != slot_.end()) return answer_.joints[it->second];
    slot_[joint] = answer_.joints.size();
    answer_.joints.push_back(ParsedJoint{joint, std::nullopt, std::nullopt});
    return answer_.joints.back();
  }

  std::vector<Lexeme> lexemes_;
  size_t pos_ = 0;
  ParsedAnswer answer_;
  std::map<int, size_t> slot_;
  std::array<std::set<int>, 2> in_section_;
};

}  // namespace

ParsedAnswer parse_answer(std::string_view text) { return AnswerParser(text).run(); }

}  // namespace taihri
