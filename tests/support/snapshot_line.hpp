#pragma once
// The "shape ..." line of a snapshot file (docs/formats.md): where the scene's
// contact normal and merge length are written, "" when there is none.
#include <fstream>
#include <string>

namespace polyelastic::test {

inline std::string snapshot_shape_line(const std::string& snapshot) {
  std::ifstream in(snapshot);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("shape ", 0) == 0) return line;
  return "";
}

}  // namespace polyelastic::test
