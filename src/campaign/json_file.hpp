#pragma once
// Reading a whole JSON file of a campaign folder (campaign.json, rank records),
// private to the campaign module. `if_unreadable` says what a missing file means here.
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "polyelastic/common/error.hpp"

namespace polyelastic::campaign_detail {

inline nlohmann::json read_json_file(const std::string& path, const std::string& if_unreadable) {
  std::ifstream f(path);
  if (!f) throw InputError(path, 0, "cannot read file (" + if_unreadable + ")");
  std::stringstream ss;
  ss << f.rdbuf();
  try {
    return nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, 0, std::string("invalid JSON: ") + e.what());
  }
}

}  // namespace polyelastic::campaign_detail
