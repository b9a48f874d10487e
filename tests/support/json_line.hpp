#pragma once
// The JSON object a command prints as its last stdout line (--json).
#include <string>

#include <nlohmann/json.hpp>

namespace polyelastic::test {

inline nlohmann::json last_json_line(const std::string& out) {
  const auto b = out.rfind("\n{");
  return nlohmann::json::parse(b == std::string::npos ? out : out.substr(b + 1));
}

}  // namespace polyelastic::test
