#pragma once
// Paper Table 1, the "Simulation" rows, AS PRINTED - for display next to a fit
// only (reference, never used in any computation). Order: n m r11 r22 r12 r23
// r44 r55 s11 s22 s12 s23 s44 s55 (parameter_names()). Shared by the commands
// that print a calibration next to the paper (fit, calibrate).
#include <algorithm>
#include <cctype>
#include <string>

#include "polyelastic/model/model.hpp"

namespace polyelastic::app {

struct Table1Row {
  const char* label;
  double v[kNumModelParameters];
};

inline constexpr Table1Row kTable1[] = {
    {"dodecahedra", {-0.378, 0.145, 2.617, 2.542, 0.225, 0.213, 1.132, 1.234, 4.151, -3.258, 0.387, 0.100, -1.694, 0.500}},
    {"icosahedra", {-0.400, 0.150, 2.547, 2.563, 0.223, 0.215, 1.154, 1.172, 4.565, -3.482, 0.500, 0.200, -2.176, 0.932}},
    {"spheres", {-0.265, 0.160, 2.490, 2.490, 0.240, 0.250, 1.065, 1.087, 3.105, -2.812, 0.255, 0.080, -2.000, 0.120}},
};

/// The Table 1 row of a shape name ("sphere", "dodecahedron", ...), or nullptr.
inline const Table1Row* table1_for(std::string shape) {
  std::transform(shape.begin(), shape.end(), shape.begin(), [](unsigned char c) { return std::tolower(c); });
  if (shape.rfind("dodecahed", 0) == 0) return &kTable1[0];
  if (shape.rfind("icosahed", 0) == 0) return &kTable1[1];
  if (shape.rfind("sphere", 0) == 0) return &kTable1[2];
  return nullptr;
}

}  // namespace polyelastic::app
