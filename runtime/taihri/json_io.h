// Reading the JSON inputs of the TAIHRI tools (extrinsics, results, ground truth, mesh joints)
// with errors that name the file and the problem on one line.
#pragma once

#include <array>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace taihri::json_io {

// The whole file; throws taihri::Error when it cannot be opened or read.
std::string read_text_file(const std::string& path);
// Throws taihri::Error "<source>: <parser message>" on malformed JSON.
nlohmann::json parse(std::string_view text, std::string_view source);
// A [x, y, z] array of finite numbers; throws taihri::Error naming `what` otherwise.
std::array<double, 3> point3(const nlohmann::json& value, const std::string& what);

}  // namespace taihri::json_io
