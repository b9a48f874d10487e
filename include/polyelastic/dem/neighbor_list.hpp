#pragma once
// O(N) neighbour search in a general (sheared, deformed) periodic cell.
//
// Binning is done in fractional coordinates s = h^-1 x: along axis k the cell
// is cut into nb_k = floor(w_k / r_c) slabs, w_k the perpendicular width.
// Since |Delta s_k| <= |Delta x| / w_k for any separation, two particles closer
// than r_c always sit in the same or adjacent bins, whatever the shape of h.
// The list is a half list (each pair once, j > i, sorted by j) in CSR form,
// with, per pair, the periodic image as an index into 27 lattice shifts:
// l_ij = x_j - x_i + h m_ij. Positions are wrapped only at a rebuild, so m_ij
// stays valid between rebuilds while h changes (shift table recomputed).
//
// Rebuild criterion (displacement + deformation). With F = h h0^-1 the cell
// deformation since the build and d_i = |x_i - F x_i^0| the non-affine
// displacement, every pair distance obeys |l| >= s_min(F) |l0| - 2 max d_i, and
// 1 - s_min(F) <= ||F - I||_F. A pair left out of the list (|l0| >= r_c, with
// r_c = 2 R_max + skin) therefore cannot touch as long as
//     2 max_i d_i + ||F - I||_F r_c < skin,
// which is what needs_rebuild() tests.
#include <array>
#include <cstdint>
#include <vector>

#include "polyelastic/dem/vec3.hpp"
#include "polyelastic/geometry/periodic_cell.hpp"

namespace polyelastic::dem {

/// Index of the lattice shift (a, b, c), each in {-1, 0, 1}.
inline int image_index(int a, int b, int c) { return (a + 1) * 9 + (b + 1) * 3 + (c + 1); }
constexpr int kZeroImage = 13;

class NeighborList {
 public:
  /// Builds the list for n particles with positions x (3n, must already be
  /// wrapped into the primary cell) and radii. Pairs with |l| < R_i + R_j + skin
  /// are kept. Returns false (list left empty, error() says why) if the cut-off
  /// is not below half the smallest cell width, where the minimum image is not
  /// unique, or if a position is not finite. threads > 1: the rows are found
  /// on that many OpenMP threads (consecutive row ranges), giving the same
  /// list, pair for pair and in the same order, as one thread.
  bool build(const PeriodicCell& cell, const double* x, const double* radius, int n, double skin,
             int threads = 1);

  /// True when the displacement/deformation bound above is exceeded.
  bool needs_rebuild(const PeriodicCell& cell, const double* x) const;

  int n_particles() const { return static_cast<int>(start_.size()) - 1; }
  int n_pairs() const { return static_cast<int>(j_.size()); }
  const int* start() const { return start_.data(); }       ///< CSR offsets, n + 1
  const int* neighbor() const { return j_.data(); }        ///< j of each pair
  const std::uint8_t* image() const { return image_.data(); }  ///< image_index of m_ij
  double cutoff() const { return rc_; }
  int builds() const { return builds_; }
  const char* error() const { return error_; }

  /// Lattice shift vectors h m for the 27 images, for the current cell.
  static void shift_table(const PeriodicCell& cell, std::array<V3, 27>& table);

  /// Index of pair (i, j), i < j, in the list, or -1 (binary search in i's row).
  int find(int i, int j) const;

 private:
  std::vector<int> start_{0};
  std::vector<int> j_;
  std::vector<std::uint8_t> image_;
  std::vector<double> x0_;          // positions at the build
  Eigen::Matrix3d h0_inv_ = Eigen::Matrix3d::Identity();
  double rc_ = 0, skin_ = 0;
  int builds_ = 0;
  const char* error_ = "";
  // scratch
  std::vector<int> bin_of_, bin_start_, bin_items_;
  std::vector<double> s_;
  std::vector<std::vector<int>> part_j_;            // per thread (threads > 1)
  std::vector<std::vector<std::uint8_t>> part_image_;
};

/// Brute-force O(N^2) reference: every pair i < j with |minimum image| < R_i + R_j + skin,
/// as (i, j) sorted. For tests.
std::vector<std::array<int, 2>> brute_force_pairs(const PeriodicCell& cell, const double* x,
                                                  const double* radius, int n, double skin);

/// Maps positions into the primary cell (fractional coordinates in [0, 1)).
void wrap_positions(const PeriodicCell& cell, double* x, int n);

}  // namespace polyelastic::dem
