#include "synthetic.hpp"

#include <cmath>
#include <cstdio>

namespace polyelastic::synthetic {

double Rng::uniform() {
  // 53 random bits, shifted off 0 so that log() below is finite.
  return (static_cast<double>(engine_() >> 11) + 0.5) * 0x1.0p-53;
}

double Rng::gauss() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  const double u1 = uniform(), u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double t = 2.0 * M_PI * u2;
  spare_ = r * std::sin(t);
  has_spare_ = true;
  return r * std::cos(t);
}

ModelParameters paper_dodecahedra() {
  ModelParameters p;
  p.n = -0.378;
  p.m = 0.145;
  p.r = TIModuli{2.617, 2.542, 0.225, 0.213, 1.132, 1.234};
  p.s = TIModuli{4.151, -3.258, 0.387, 0.100, -1.694, 0.500};
  return p;
}

ModelParameters consistent_dodecahedra() {
  ModelParameters p = paper_dodecahedra();
  p.r.C44 = (p.r.C22 - p.r.C23) / 2;
  p.s.C44 = (p.s.C22 - p.s.C23) / 2;
  p.s.C11 = -(2 * p.s.C22 + 4 * p.s.C12 + 2 * p.s.C23);  // sum_w s = 0
  // Gauge sum_w r = 1 (rescaling keeps the two relations above).
  const double c = (p.r.C11 + 2 * p.r.C22 + 4 * p.r.C12 + 2 * p.r.C23) / 9;
  p.n *= c;
  p.m *= c;
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    p.r.set(id, p.r.get(id) / c);
    p.s.set(id, p.s.get(id) / c);
  }
  return p;
}

std::vector<PathSpec> campaign_paths(int n_pre, int n_post, double excess) {
  // Larger friction: lower Phi Z_c and larger a_c at the peak (paper Fig. 7).
  const double mu[] = {0.1, 0.2, 0.4, 0.8};
  const double x_peak[] = {5.6, 5.1, 4.7, 4.4};
  const double a_peak[] = {0.22, 0.30, 0.36, 0.40};
  const double eps_peak[] = {0.035, 0.045, 0.055, 0.065};
  std::vector<PathSpec> v;
  for (int f = 0; f < 4; ++f) {
    PathSpec s;
    s.mu = mu[f];
    s.phi_zc_peak = x_peak[f];
    s.ac_peak = a_peak[f];
    s.eps_peak = eps_peak[f];
    s.n_pre = n_pre;
    s.n_post = n_post;
    s.post_peak_excess = excess;
    v.push_back(s);
  }
  return v;
}

std::array<double, 6> default_sigma_rel() { return {0.01, 0.01, 0.02, 0.02, 0.01, 0.01}; }

Trajectory make_trajectory(const ModelParameters& p, const PathSpec& path,
                           const std::array<double, 6>& sigma_rel, Rng& rng, const std::string& shape,
                           double alpha_t, std::uint64_t seed_label) {
  Trajectory t;
  t.metadata["shape"] = shape;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", alpha_t);
  t.metadata["alpha_t"] = buf;
  t.metadata["k_n"] = "1";
  t.metadata["d_definition"] = "diameter of the sphere of equal volume";
  t.metadata["p_over_estar"] = "1e-4";
  t.metadata["seed"] = std::to_string(seed_label);
  std::snprintf(buf, sizeof buf, "%g", path.mu);
  t.metadata["mu"] = buf;
  t.metadata["version"] = "polyelastic 0.1.0 synthetic generator (tests/fit/synthetic.cpp)";
  t.metadata["synthetic"] =
      "SYNTHETIC, NOT DEM DATA: moduli from Eq. 29 with the paper's Table 1 dodecahedra parameters "
      "plus Gaussian relative noise (C11 C22 C44 C55: 1%, C12 C23: 2%); kinematics and counts illustrative";

  const int n = path.n_pre + path.n_post;
  const long np = 1000;
  // Contact-type fractions of the paper's dodecahedra (Fig. 8): 0.5, 0.36, 0.14.
  const double fs = 0.5, fd = 0.36, ft = 0.14, wmean = fs + 2 * fd + 3 * ft;
  for (int k = 0; k < n; ++k) {
    // s: 0 at the isotropic start, 1 at the peak, up to 3 at the end.
    const double s = k < path.n_pre ? static_cast<double>(k) / (path.n_pre - 1)
                                    : 1.0 + 2.0 * (k - path.n_pre + 1) / path.n_post;
    double x_target, a, qp;
    const double qp_peak = 0.9;
    if (s <= 1.0) {
      x_target = path.phi_zc0 - (path.phi_zc0 - path.phi_zc_peak) * (1 - std::exp(-3 * s)) / (1 - std::exp(-3.0));
      a = path.ac_peak * (1 - std::exp(-4 * s)) / (1 - std::exp(-4.0));
      qp = qp_peak * (1 - std::exp(-5 * s)) / (1 - std::exp(-5.0));
    } else {
      x_target = path.phi_zc_peak - 0.15 * (s - 1);
      a = path.ac_peak * (1 - 0.15 * (s - 1));
      qp = qp_peak * (1 - 0.1 * (s - 1));
    }
    TrajectoryRow r;
    r.eps_q = path.eps_peak * s;
    r.eps_z = 0.75 * r.eps_q;
    r.q_over_p = qp;
    r.p_over_estar = 1e-4;
    r.phi = 0.61 - 0.01 * s;
    // Integer contact counts near the target Z_c; Z_c by Eq. 12 from them, so
    // that the columns are consistent and Phi Z_c is what the model sees.
    const double zc_target = x_target / r.phi;
    const double nc = zc_target * np / (2 * wmean);
    r.n_simple = std::lround(fs * nc);
    r.n_double = std::lround(fd * nc);
    r.n_triple = std::lround(ft * nc);
    r.n_particles = np;
    r.n_rattlers = 20 + std::lround(10 * s);
    r.zc = 2.0 * static_cast<double>(r.n_simple + 2 * r.n_double + 3 * r.n_triple) / np;  // Eq. 12
    // The model's count is Eq. 12's over all N_p particles, so both columns
    // carry it: a fit in either count sees the same Phi Z_c.
    r.zc_all = r.zc;
    r.z = 2.0 * static_cast<double>(r.n_simple + r.n_double + r.n_triple) /
          static_cast<double>(np - r.n_rattlers);
    r.ac = a;
    const double x = r.phi * r.zc;
    const double excess = s > 1.0 ? 1.0 + path.post_peak_excess * (s - 1) / 2 : 1.0;
    TIModuli c;
    for (std::size_t j = 0; j < kNumTIModuli; ++j) {
      const auto id = static_cast<Modulus>(j);
      c.set(id, p.modulus(id, x, a, path.mu) * excess * (1 + sigma_rel[j] * rng.gauss()));
    }
    r.C11 = c.C11;
    r.C22 = c.C22;
    r.C12 = c.C12;
    r.C23 = c.C23;
    r.C44 = c.C44;
    r.C55 = c.C55;
    r.K = c.K();  // Eq. 23, as the DEM campaign computes it
    r.sym_residual = c.sym_residual();
    r.xi = s <= 1.0 ? 0.2 + 0.1 * s : 0.3 + 0.3 * (s - 1);
    r.inertial_number = 5e-4;
    r.method = "synthetic";
    t.rows.push_back(r);
  }
  return t;
}

std::vector<Trajectory> make_campaign(const ModelParameters& p, const std::vector<PathSpec>& paths,
                                      const std::array<double, 6>& sigma_rel, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Trajectory> v;
  for (std::size_t f = 0; f < paths.size(); ++f) {
    v.push_back(make_trajectory(p, paths[f], sigma_rel, rng, "dodecahedron", 0.8, seed));
    v.back().path = "synthetic-mu" + v.back().metadata["mu"];
  }
  return v;
}

}  // namespace polyelastic::synthetic
