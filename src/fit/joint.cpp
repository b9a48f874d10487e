// Joint Ceres fit of Eq. 29 to all used moduli of all selected rows.
//
// One parameter block holds the 14 parameters of Eq. 29 (the 20 of Eq. 29'
// with the friction slope) in parameter_names() order, on
// an affine manifold {p : C p = d} (the gauge and, with constraints, the
// consistency relations; see fit.hpp): Ceres then moves only within the
// relations, which hold exactly at every iterate, and ceres::Covariance
// returns the ambient covariance, singular along the normals of the
// relations, in the order the calibration file stores.
//
// Outer loop: the weights 1 / (sigma_j C_model) are frozen during a solve and
// updated from the new model and (when estimated) the new sigma_j between
// solves, until both stop changing. A fixed point is the generalized least
// squares estimate with the estimated variance components.
#include <cmath>
#include <memory>

#include <Eigen/Dense>
#include <ceres/ceres.h>

#include "internal.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic::fit_detail {

namespace {

// x + A delta with A an orthonormal basis of the null space of C: the plus
// of an affine subspace. Minus is the least-squares inverse A^T (y - x).
class AffineManifold final : public ceres::Manifold {
 public:
  explicit AffineManifold(Eigen::MatrixXd basis) : A_(std::move(basis)) {}
  int AmbientSize() const override { return static_cast<int>(A_.rows()); }
  int TangentSize() const override { return static_cast<int>(A_.cols()); }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    Eigen::Map<const Eigen::VectorXd> xv(x, A_.rows()), dv(delta, A_.cols());
    Eigen::Map<Eigen::VectorXd>(x_plus_delta, A_.rows()) = xv + A_ * dv;
    return true;
  }
  bool PlusJacobian(const double*, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        jacobian, A_.rows(), A_.cols()) = A_;
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    Eigen::Map<const Eigen::VectorXd> yv(y, A_.rows()), xv(x, A_.rows());
    Eigen::Map<Eigen::VectorXd>(y_minus_x, A_.cols()) = A_.transpose() * (yv - xv);
    return true;
  }
  bool MinusJacobian(const double*, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        jacobian, A_.cols(), A_.rows()) = A_.transpose();
    return true;
  }

 private:
  Eigen::MatrixXd A_;
};

// s_ij + t_ij mu of Eq. 29' in the parameter block. Without a friction slope
// the block is Eq. 29's 14 parameters alone (kSlope false; t = 0 is then not
// a parameter of the problem at all, see fit_joint).
template <bool kSlope, typename T>
T slope_at(const T* p, int j, double mu) {
  if constexpr (kSlope) return p[2 + 6 + j] + p[2 + 12 + j] * T(mu);
  else return p[2 + 6 + j];
}

// One modulus of one row, Eq. 29 (29'), weighted by 1 / (sigma_j C_model) read
// through a pointer so the outer loop can update it without rebuilding.
template <bool kSlope>
struct ModulusResidual {
  double x, a, mu, y;
  int j;
  const double* weight;
  template <typename T>
  bool operator()(const T* p, T* residual) const {
    const T model = eq29(p[kIndexN], p[kIndexM], p[2 + j], slope_at<kSlope>(p, j, mu), T(x), T(a));
    residual[0] = (model - T(y)) * (*weight);
    return true;
  }
};

// All used moduli of one row, Eq. 29, as relative residuals
// (model - y) / C_model (C_model from the previous iterate, through inv_mu)
// whitened by W = L^-1, R = L L^T the rows' residual covariance (rows and
// columns of unused moduli zero): the squared norm is e^T R^-1 e.
template <bool kSlope>
struct RowResidual {
  double x, a, mu;
  std::array<double, 6> y;
  const double* inv_mu;  // 6 per row
  const Eigen::Matrix<double, 6, 6>* W;
  template <typename T>
  bool operator()(const T* p, T* residual) const {
    T e[6];
    for (int j = 0; j < 6; ++j)
      e[j] = (eq29(p[kIndexN], p[kIndexM], p[2 + j], slope_at<kSlope>(p, j, mu), T(x), T(a)) - T(y[j])) * inv_mu[j];
    for (int r = 0; r < 6; ++r) {
      residual[r] = T(0);
      for (int j = 0; j <= r; ++j) residual[r] += (*W)(r, j) * e[j];  // W is lower triangular
    }
    return true;
  }
};

Eigen::VectorXd project(const Eigen::VectorXd& p, const Eigen::MatrixXd& C, const Eigen::VectorXd& d) {
  // Closest point of {C p = d}: p - C^T (C C^T)^-1 (C p - d).
  const Eigen::MatrixXd CCt = C * C.transpose();
  const Eigen::VectorXd lambda = CCt.ldlt().solve(C * p - d);
  return p - C.transpose() * lambda;
}

}  // namespace

FitResult fit_joint(const FitData& data, const FitOptions& o, const ParameterVector& start) {
  Eigen::MatrixXd C;
  Eigen::VectorXd d;
  relations(o, &C, &d);
  const int k = static_cast<int>(C.rows());
  // Without a friction slope the last six relations hold t = 0 (relations()):
  // Ceres then sees a block of Eq. 29's 14 parameters alone (the first 14 of
  // p; t stays 0), exactly the problem of before the slope existed, so that
  // no existing fit changed by a bit.
  const bool slope = o.friction_slope;
  const int np = slope ? kNumModelParameters : kNumEq29Parameters;
  const int kr = slope ? k : k - static_cast<int>(kNumTIModuli);
  const Eigen::MatrixXd Cr = C.topLeftCorner(kr, np);
  // Null-space basis from a full QR of Cr^T: its last np - kr columns.
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(Cr.transpose());
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(np, np);
  const Eigen::MatrixXd basis = Q.rightCols(np - kr);

  FitResult res;
  res.n_free = np - kr;
  ParameterVector p = ParameterVector::Zero();
  p.head(np) = project(Eigen::VectorXd(start.head(np)), Cr, d.head(kr));

  const std::size_t N = data.rows();
  std::vector<double> weight(N * 6, 0.0);
  struct Block { std::size_t i; int j; };
  std::vector<Block> blocks;
  // Correlated weights: 1 / C_model per datum (in `weight`) and the whitening
  // matrix of the current residual covariance R.
  const bool correlated = o.weights == FitWeights::Correlated;
  std::vector<int> used;
  for (int j = 0; j < 6; ++j)
    if (data.use[j]) used.push_back(j);
  const int k_used = static_cast<int>(used.size());
  Eigen::Matrix<double, 6, 6> R = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 6> W = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 6> Rinv = Eigen::Matrix<double, 6, 6>::Zero();  // on the used moduli

  ceres::Problem::Options popt;
  popt.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popt.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  AffineManifold manifold(basis);
  std::unique_ptr<ceres::LossFunction> loss;
  const double scale = o.loss_scale > 0 ? o.loss_scale : (o.loss == FitLoss::Huber ? 1.345 : 2.385);
  if (o.loss == FitLoss::Huber) loss = std::make_unique<ceres::HuberLoss>(scale);
  if (o.loss == FitLoss::Cauchy) loss = std::make_unique<ceres::CauchyLoss>(scale);
  for (std::size_t i = 0; i < N; ++i) {
    if (correlated) {
      ceres::CostFunction* cost;
      if (slope)
        cost = new ceres::AutoDiffCostFunction<RowResidual<true>, 6, kNumModelParameters>(
            new RowResidual<true>{data.x[i], data.a[i], data.friction[i], data.y[i], &weight[i * 6], &W});
      else
        cost = new ceres::AutoDiffCostFunction<RowResidual<false>, 6, kNumEq29Parameters>(
            new RowResidual<false>{data.x[i], data.a[i], data.friction[i], data.y[i], &weight[i * 6], &W});
      problem.AddResidualBlock(cost, nullptr, p.data());
    }
    for (int j = 0; j < 6; ++j) {
      if (!data.use[j]) continue;
      if (!correlated) {
        ceres::CostFunction* cost;
        if (slope)
          cost = new ceres::AutoDiffCostFunction<ModulusResidual<true>, 1, kNumModelParameters>(
              new ModulusResidual<true>{data.x[i], data.a[i], data.friction[i], data.y[i][j], j, &weight[i * 6 + j]});
        else
          cost = new ceres::AutoDiffCostFunction<ModulusResidual<false>, 1, kNumEq29Parameters>(
              new ModulusResidual<false>{data.x[i], data.a[i], data.friction[i], data.y[i][j], j, &weight[i * 6 + j]});
        problem.AddResidualBlock(cost, loss.get(), p.data());
      }
      blocks.push_back({i, j});
    }
  }
  problem.SetManifold(p.data(), &manifold);

  ceres::Solver::Options sopt;
  sopt.linear_solver_type = ceres::DENSE_QR;
  sopt.max_num_iterations = o.max_iterations;
  // Tight tolerances: the answer must be converged far below its own sigma.
  sopt.function_tolerance = 1e-14;
  sopt.gradient_tolerance = 1e-14;
  sopt.parameter_tolerance = 1e-12;
  sopt.num_threads = 1;
  sopt.logging_type = ceres::SILENT;

  ceres::Covariance::Options copt;
  copt.algorithm_type = ceres::DENSE_SVD;
  copt.num_threads = 1;

  std::array<double, 6> sigma{};
  if (o.sigma_rel) {
    sigma = *o.sigma_rel;
  } else {
    // Start from the scatter about the starting point with a nominal
    // leverage; the loop corrects both.
    std::array<double, 6> lev;
    lev.fill(static_cast<double>(res.n_free) / 6.0);
    sigma = estimate_sigma(data, p, lev, o.loss != FitLoss::None);
  }
  if (correlated)
    for (int j : used) R(j, j) = sigma[j] * sigma[j];

  // R -> its inverse and the whitening W = L^-1 (R = L L^T) on the used moduli.
  auto set_whitening = [&]() {
    Eigen::MatrixXd Ru(k_used, k_used);
    for (int a = 0; a < k_used; ++a)
      for (int b = 0; b < k_used; ++b) Ru(a, b) = R(used[a], used[b]);
    const Eigen::LLT<Eigen::MatrixXd> llt(Ru);
    if (llt.info() != Eigen::Success)
      throw NumericalError("joint fit: the covariance of the residuals is not positive definite "
                           "(moduli that are exact linear combinations of each other?)");
    const Eigen::MatrixXd L = llt.matrixL();
    const Eigen::MatrixXd Linv = L.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(k_used, k_used));
    const Eigen::MatrixXd Ri = llt.solve(Eigen::MatrixXd::Identity(k_used, k_used));
    W.setZero();
    Rinv.setZero();
    // Residual r of RowResidual runs over all 6 slots; put row a of L^-1 in the
    // slot of the a-th used modulus, so that W stays lower triangular.
    for (int a = 0; a < k_used; ++a)
      for (int b = 0; b < k_used; ++b) {
        W(used[a], used[b]) = Linv(a, b);
        Rinv(used[a], used[b]) = Ri(a, b);
      }
  };
  auto set_weights = [&](const ParameterVector& q) {
    const ModelParameters mp = ModelParameters::from_vector(q);
    for (const auto& b : blocks) {
      const double mu = mp.modulus(static_cast<Modulus>(b.j), data.x[b.i], data.a[b.i], data.friction[b.i]);
      if (!(mu > 0))
        throw NumericalError(data.where[b.i] + ": the model gives " + name(static_cast<Modulus>(b.j)) +
                             " <= 0 during the fit; the relative-error model needs positive moduli");
      weight[b.i * 6 + b.j] = correlated ? 1.0 / mu : 1.0 / (sigma[b.j] * mu);
    }
    if (correlated) set_whitening();
  };
  // Leverage sums per modulus: the modulus' share of the trace of the hat
  // matrix G Cov G^T Omega^-1, Omega = blockdiag(D_i R D_i), D_i = diag(C_model)
  // (independent weights: R diagonal, h = w^2 g^T Cov g).
  auto leverages = [&](const ParameterVector& q, const Matrix14& c) {
    const ModelParameters mp = ModelParameters::from_vector(q);
    std::array<double, 6> lev{};
    if (!correlated) {
      for (const auto& b : blocks) {
        const ParameterVector g =
            mp.gradient_parameters(static_cast<Modulus>(b.j), data.x[b.i], data.a[b.i], data.friction[b.i]);
        const double wgt = weight[b.i * 6 + b.j];
        lev[b.j] += wgt * wgt * g.dot(c * g);
      }
      return lev;
    }
    Eigen::Matrix<double, 6, kNumModelParameters> G = Eigen::Matrix<double, 6, kNumModelParameters>::Zero();
    for (std::size_t i = 0; i < N; ++i) {
      for (int j : used) G.row(j) = weight[i * 6 + j] * mp.gradient_parameters(static_cast<Modulus>(j), data.x[i], data.a[i], data.friction[i]).transpose();
      const Eigen::Matrix<double, 6, 6> A = G * c * G.transpose();  // relative units: D^-1 G Cov G^T D^-1
      const Eigen::Matrix<double, 6, 6> H = A * Rinv;
      for (int j : used) lev[j] += H(j, j);
    }
    return lev;
  };
  // Residual covariance of the rows (relative residuals at q, dof-corrected).
  auto estimate_R = [&](const ParameterVector& q, const std::array<double, 6>& lev) {
    const ModelParameters mp = ModelParameters::from_vector(q);
    Eigen::Matrix<double, 6, 6> S = Eigen::Matrix<double, 6, 6>::Zero();
    std::array<double, 6> e{};
    for (std::size_t i = 0; i < N; ++i) {
      for (int j : used) {
        const double mu = mp.modulus(static_cast<Modulus>(j), data.x[i], data.a[i], data.friction[i]);
        e[j] = (data.y[i][j] - mu) / mu;
      }
      for (int a : used)
        for (int b : used) S(a, b) += e[a] * e[b];
    }
    for (int a : used) {
      const double dof = static_cast<double>(N) - lev[a];
      if (!(dof > 0)) throw NumericalError(std::string("too few rows to estimate the noise of ") + kModulusNames[a]);
    }
    Eigen::Matrix<double, 6, 6> out = Eigen::Matrix<double, 6, 6>::Zero();
    for (int a : used)
      for (int b : used)
        out(a, b) = S(a, b) / std::sqrt((static_cast<double>(N) - lev[a]) * (static_cast<double>(N) - lev[b]));
    for (int a : used) out(a, a) = std::max(out(a, a), kSigmaFloor * kSigmaFloor);
    return out;
  };
  auto covariance = [&](Matrix14* out) {
    ceres::Covariance cov(copt);
    std::vector<std::pair<const double*, const double*>> pairs = {{p.data(), p.data()}};
    if (!cov.Compute(pairs, &problem))
      throw NumericalError("joint fit: the parameters are not identifiable from the selected rows "
                           "(singular Jacobian: too few rows, or no spread in Phi Z_c or a_c)");
    // The block's covariance (np x np); t's rows stay zero without a slope.
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(np, np);
    cov.GetCovarianceBlock(p.data(), p.data(), m.data());
    out->setZero();
    out->topLeftCorner(np, np) = 0.5 * (m + m.transpose());
  };

  Matrix14 cov = Matrix14::Zero();
  bool converged = false;
  double last_dsigma = NAN, last_dp = NAN;  // of the last reweighting, for the message
  // Correlated weights: R is re-estimated with the parameters until both stop
  // changing (iterated feasible GLS, the Gaussian maximum likelihood). That
  // minimises det R and needs many rows per estimated covariance: on 25 rows
  // of one N = 8000 packing it went to n = +0.006, m = 0.076 with sigma(C44)
  // 43 % (collinear residuals instead of small ones), hence the row bound in
  // fit.cpp. Two-step FGLS (R once, from the independent fit) was tried: it
  // stays near the independent fit, whose C12-sink residuals then set R.
  for (int it = 0; it < o.max_reweightings; ++it) {
    set_weights(p);
    const ParameterVector before = p;
    ceres::Solver::Summary summary;
    ceres::Solve(sopt, &problem, &summary);
    res.iterations += static_cast<int>(summary.iterations.size());
    if (!summary.IsSolutionUsable())
      throw NumericalError("joint fit: Ceres failed: " + summary.message);
    covariance(&cov);
    res.reweightings = it + 1;

    std::array<double, 6> next = sigma;
    double dsigma = 0, dp = 0;
    if (correlated) {
      const Eigen::Matrix<double, 6, 6> Rn = estimate_R(p, leverages(p, cov));
      for (int a : used) {
        next[a] = std::sqrt(Rn(a, a));
        for (int b : used) dsigma = std::max(dsigma, std::abs(Rn(a, b) - R(a, b)) / std::sqrt(R(a, a) * R(b, b)));
      }
      R = Rn;
    } else {
      if (!o.sigma_rel) next = estimate_sigma(data, p, leverages(p, cov), o.loss != FitLoss::None);
      for (int j = 0; j < 6; ++j)
        if (data.use[j]) dsigma = std::max(dsigma, std::abs(next[j] / sigma[j] - 1.0));
    }
    for (int q = 0; q < kNumModelParameters; ++q)
      if (cov(q, q) > 0) dp = std::max(dp, std::abs(p[q] - before[q]) / std::sqrt(cov(q, q)));
    sigma = next;
    last_dsigma = dsigma;
    last_dp = dp;
    if (dsigma < 1e-7 && dp < 1e-6) {
      converged = true;
      break;
    }
  }
  // Final weights and covariance with the final sigma and model.
  set_weights(p);
  covariance(&cov);
  // Leverage sums per modulus at the optimum: the degrees of freedom the
  // parameters take from each modulus (model-error covariance, fit.cpp).
  res.leverage = leverages(p, cov);

  res.p = p;
  res.cov = cov;
  res.sigma_rel = sigma;
  res.converged = converged;
  res.chi2 = 0;
  {
    const ModelParameters mp = ModelParameters::from_vector(p);
    if (correlated) {
      Eigen::Matrix<double, 6, 1> e = Eigen::Matrix<double, 6, 1>::Zero();
      for (std::size_t i = 0; i < N; ++i) {
        for (int j : used) {
          const double mu = mp.modulus(static_cast<Modulus>(j), data.x[i], data.a[i], data.friction[i]);
          e[j] = (data.y[i][j] - mu) / mu;
        }
        res.chi2 += e.dot(Rinv * e);
      }
      res.correlation = R;
    } else {
      for (const auto& b : blocks) {
        const double mu = mp.modulus(static_cast<Modulus>(b.j), data.x[b.i], data.a[b.i], data.friction[b.i]);
        res.chi2 += std::pow((data.y[b.i][b.j] - mu) / (sigma[b.j] * mu), 2);
      }
    }
  }
  const std::string kind = correlated ? "joint Ceres fit (correlated weights)" : "joint Ceres fit";
  res.message = converged ? kind + " converged (" + std::to_string(res.reweightings) +
                                " reweightings, " + std::to_string(res.iterations) + " Ceres iterations)"
                          : kind + ": weights/sigma not converged after " +
                                std::to_string(res.reweightings) + " reweightings (last change: sigma " +
                                std::to_string(last_dsigma) + " relative, needed < 1e-7; parameters " +
                                std::to_string(last_dp) + " standard errors, needed < 1e-6)";
  return res;
}

}  // namespace polyelastic::fit_detail
