// Reading the JSON inputs of the TAIHRI tools (extrinsics, results, ground truth, mesh joints)
// with errors that name the file and the problem on one line.
#pragma once

#include <array>
#include <cmath>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "taihri/error.h"

namespace taihri::json_io {

// The whole file; throws taihri::Error when it cannot be opened or read.
std::string read_text_file(const std::string& path);
// Throws taihri::Error "<source>:<line>:<column>: malformed JSON (<what is wrong>); expected
// <expected>" on malformed JSON.
nlohmann::json parse(std::string_view text, std::string_view source, std::string_view expected = "");
// nlohmann's message without its "[json.exception.parse_error.101] parse error at line 1, column
// 5: " prefix, whose place the caller states in its own words.
std::string parser_detail(const nlohmann::json::exception& e);
// An array of N finite numbers ([u, v] or [x, y, z]); throws taihri::Error naming `what`
// otherwise.
template <size_t N>
std::array<double, N> point(const nlohmann::json& value, const std::string& what) {
  if (!value.is_array() || value.size() != N) {
    throw Error(what + " is not an array of " + std::to_string(N) + " numbers");
  }
  std::array<double, N> p{};
  for (size_t i = 0; i < N; ++i) {
    if (!value[i].is_number() || !std::isfinite(value[i].get<double>())) {
      throw Error(what + " has a non-finite or non-numeric coordinate");
    }
    p[i] = value[i].get<double>();
  }
  return p;
}

}  // namespace taihri::json_io
