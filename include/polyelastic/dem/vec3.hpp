#pragma once
// A minimal 3-vector of doubles for the DEM hot loops. Eigen's fixed-size
// vectors would do as well; this keeps the pair loop free of expression
// templates so that its generated code is easy to read in a profiler.
#include <cmath>

namespace polyelastic::dem {

struct V3 {
  double x = 0, y = 0, z = 0;
  constexpr V3() = default;
  constexpr V3(double a, double b, double c) : x(a), y(b), z(c) {}
  static V3 load(const double* p) { return {p[0], p[1], p[2]}; }
  void store(double* p) const { p[0] = x; p[1] = y; p[2] = z; }
  V3& operator+=(const V3& o) { x += o.x; y += o.y; z += o.z; return *this; }
  V3& operator-=(const V3& o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
  V3& operator*=(double s) { x *= s; y *= s; z *= s; return *this; }
};

inline V3 operator+(V3 a, const V3& b) { return a += b; }
inline V3 operator-(V3 a, const V3& b) { return a -= b; }
inline V3 operator-(const V3& a) { return {-a.x, -a.y, -a.z}; }
inline V3 operator*(double s, V3 a) { return a *= s; }
inline V3 operator*(V3 a, double s) { return a *= s; }
inline double dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(const V3& a, const V3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm2(const V3& a) { return dot(a, a); }
inline double norm(const V3& a) { return std::sqrt(dot(a, a)); }

/// Row-major 3x3 matrix times vector (m[3*r + c]).
inline V3 matvec(const double* m, const V3& v) {
  return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
          m[6] * v.x + m[7] * v.y + m[8] * v.z};
}

}  // namespace polyelastic::dem
