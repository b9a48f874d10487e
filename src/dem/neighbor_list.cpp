#include "polyelastic/dem/neighbor_list.hpp"

#include <algorithm>
#include <cmath>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace polyelastic::dem {

void wrap_positions(const PeriodicCell& cell, double* x, int n) {
  // Only particles outside the primary cell move, by a lattice vector, so that
  // the others keep their positions to the last bit.
  const Eigen::Matrix3d& h = cell.h();
  const Eigen::Matrix3d& hi = cell.h_inv();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d xi(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
    const Eigen::Vector3d s = hi * xi;
    const Eigen::Vector3d m(std::floor(s[0]), std::floor(s[1]), std::floor(s[2]));
    if (m.isZero(0.0) || !m.allFinite()) continue;
    const Eigen::Vector3d w = xi - h * m;
    for (int k = 0; k < 3; ++k) x[3 * i + k] = w[k];
  }
}

void NeighborList::shift_table(const PeriodicCell& cell, std::array<V3, 27>& table) {
  const Eigen::Matrix3d& h = cell.h();
  for (int a = -1; a <= 1; ++a)
    for (int b = -1; b <= 1; ++b)
      for (int c = -1; c <= 1; ++c) {
        const Eigen::Vector3d s = h * Eigen::Vector3d(a, b, c);
        table[image_index(a, b, c)] = V3(s[0], s[1], s[2]);
      }
}

bool NeighborList::build(const PeriodicCell& cell, const double* x, const double* radius, int n,
                         double skin, int threads) {
  ++builds_;
  skin_ = skin;
  double rmax = 0;
  for (int i = 0; i < n; ++i) rmax = std::max(rmax, radius[i]);
  rc_ = 2 * rmax + skin;
  start_.assign(n + 1, 0);
  j_.clear();
  image_.clear();
  x0_.assign(x, x + 3 * n);
  h0_inv_ = cell.h_inv();
  error_ = "";
  if (!(rc_ < 0.5 * cell.min_width())) {
    error_ = "interaction cut-off 2 R_max + skin is not below half the smallest cell width";
    return false;
  }

  // Fractional coordinates and bins.
  int nb[3];
  for (int k = 0; k < 3; ++k) nb[k] = std::max(1, static_cast<int>(std::floor(cell.width(k) / rc_)));
  const int nbins = nb[0] * nb[1] * nb[2];
  s_.resize(3 * n);
  bin_of_.resize(n);
  bin_start_.assign(nbins + 1, 0);
  const Eigen::Matrix3d& hi = cell.h_inv();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d s = hi * Eigen::Vector3d(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
    if (!s.allFinite()) {
      error_ = "a particle position is not finite";
      start_.assign(n + 1, 0);
      return false;
    }
    int b[3];
    for (int k = 0; k < 3; ++k) {
      s_[3 * i + k] = s[k];
      b[k] = std::min(nb[k] - 1, std::max(0, static_cast<int>(std::floor(s[k] * nb[k]))));
    }
    bin_of_[i] = (b[0] * nb[1] + b[1]) * nb[2] + b[2];
    ++bin_start_[bin_of_[i] + 1];
  }
  for (int b = 0; b < nbins; ++b) bin_start_[b + 1] += bin_start_[b];
  bin_items_.resize(n);
  {
    std::vector<int> fill(bin_start_.begin(), bin_start_.end() - 1);
    for (int i = 0; i < n; ++i) bin_items_[fill[bin_of_[i]]++] = i;
  }
  // Neighbouring bin offsets: with fewer than 3 bins along an axis, -1 and +1
  // would visit the same bin twice; the image is found by rounding anyway.
  std::vector<int> off[3];
  for (int k = 0; k < 3; ++k) {
    if (nb[k] >= 3) off[k] = {-1, 0, 1};
    else if (nb[k] == 2) off[k] = {0, 1};
    else off[k] = {0};
  }
  const Eigen::Matrix3d& h = cell.h();
  const double* hm = h.data();  // column-major
  // Rows [i0, i1) into (jv, iv); row sizes into start_[i + 1]. Every row is
  // sorted by j, so a list assembled from consecutive row ranges is the same
  // list, pair for pair, whichever thread filled which range.
  const auto fill_rows = [&](int i0, int i1, std::vector<int>& jv, std::vector<std::uint8_t>& iv) {
    std::vector<std::pair<int, std::uint8_t>> row;
    for (int i = i0; i < i1; ++i) {
      row.clear();
      const int bi = bin_of_[i];
      const int bx = bi / (nb[1] * nb[2]), by = (bi / nb[2]) % nb[1], bz = bi % nb[2];
      for (int ox : off[0])
        for (int oy : off[1])
          for (int oz : off[2]) {
            const int cx = (bx + ox + nb[0]) % nb[0], cy = (by + oy + nb[1]) % nb[1],
                      cz = (bz + oz + nb[2]) % nb[2];
            const int b = (cx * nb[1] + cy) * nb[2] + cz;
            for (int q = bin_start_[b]; q < bin_start_[b + 1]; ++q) {
              const int j = bin_items_[q];
              if (j <= i) continue;
              double ds[3];
              int m[3];
              for (int k = 0; k < 3; ++k) {
                ds[k] = s_[3 * j + k] - s_[3 * i + k];
                m[k] = -static_cast<int>(std::nearbyint(ds[k]));
                ds[k] += m[k];
              }
              const double dx = hm[0] * ds[0] + hm[3] * ds[1] + hm[6] * ds[2];
              const double dy = hm[1] * ds[0] + hm[4] * ds[1] + hm[7] * ds[2];
              const double dz = hm[2] * ds[0] + hm[5] * ds[1] + hm[8] * ds[2];
              const double rc = radius[i] + radius[j] + skin;
              if (dx * dx + dy * dy + dz * dz < rc * rc)
                row.emplace_back(j, static_cast<std::uint8_t>(image_index(m[0], m[1], m[2])));
            }
          }
      std::sort(row.begin(), row.end());
      for (const auto& [j, img] : row) {
        jv.push_back(j);
        iv.push_back(img);
      }
      start_[i + 1] = static_cast<int>(row.size());
    }
  };
  int T = std::max(1, threads);
#ifndef _OPENMP
  T = 1;
#endif
  if (T == 1) {
    fill_rows(0, n, j_, image_);
  } else {
    part_j_.resize(T);
    part_image_.resize(T);
    for (int t = 0; t < T; ++t) {
      part_j_[t].clear();
      part_image_[t].clear();
    }
#ifdef _OPENMP
#pragma omp parallel num_threads(T)
    {
      const int id = omp_get_thread_num();
      const int nt = omp_get_num_threads();  // may be fewer than asked for
      fill_rows(static_cast<int>(static_cast<long>(n) * id / nt),
                static_cast<int>(static_cast<long>(n) * (id + 1) / nt), part_j_[id], part_image_[id]);
    }
    std::size_t total = 0;
    for (const auto& p : part_j_) total += p.size();
    j_.reserve(total);
    image_.reserve(total);
    for (int t = 0; t < T; ++t) {
      j_.insert(j_.end(), part_j_[t].begin(), part_j_[t].end());
      image_.insert(image_.end(), part_image_[t].begin(), part_image_[t].end());
    }
#endif
  }
  for (int i = 0; i < n; ++i) start_[i + 1] += start_[i];
  return true;
}

bool NeighborList::needs_rebuild(const PeriodicCell& cell, const double* x) const {
  const int n = n_particles();
  const Eigen::Matrix3d F = cell.h() * h0_inv_;
  const double e = (F - Eigen::Matrix3d::Identity()).norm();
  const double budget = skin_ - e * rc_;
  if (budget <= 0) return true;
  const double lim2 = 0.25 * budget * budget;  // (2 d_max < budget)
  const double* f = F.data();  // column-major
  for (int i = 0; i < n; ++i) {
    const double* p = &x0_[3 * i];
    const double dx = x[3 * i] - (f[0] * p[0] + f[3] * p[1] + f[6] * p[2]);
    const double dy = x[3 * i + 1] - (f[1] * p[0] + f[4] * p[1] + f[7] * p[2]);
    const double dz = x[3 * i + 2] - (f[2] * p[0] + f[5] * p[1] + f[8] * p[2]);
    // !(a < b) also catches NaN: a non-finite state forces a rebuild, which fails loudly.
    if (!(dx * dx + dy * dy + dz * dz < lim2)) return true;
  }
  return false;
}

int NeighborList::find(int i, int j) const {
  const int* b = j_.data() + start_[i];
  const int* e = j_.data() + start_[i + 1];
  const int* p = std::lower_bound(b, e, j);
  return (p != e && *p == j) ? static_cast<int>(p - j_.data()) : -1;
}

std::vector<std::array<int, 2>> brute_force_pairs(const PeriodicCell& cell, const double* x,
                                                  const double* radius, int n, double skin) {
  std::vector<std::array<int, 2>> out;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const Eigen::Vector3d d = cell.minimum_image(
          Eigen::Vector3d(x[3 * j] - x[3 * i], x[3 * j + 1] - x[3 * i + 1], x[3 * j + 2] - x[3 * i + 2]));
      const double rc = radius[i] + radius[j] + skin;
      if (d.squaredNorm() < rc * rc) out.push_back({i, j});
    }
  return out;
}

}  // namespace polyelastic::dem
