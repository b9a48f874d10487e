// Joint Ceres fit of Eq. 29 to all used moduli of all selected rows.
//
// One parameter block holds the 14 parameters in parameter_names() order, on
// an affine manifold {p : C p = d} (the gauge and, with constraints, the
// consistency relations; see fit.hpp): Ceres then moves only within the
// relations, which hold exactly at every iterate, and ceres::Covariance
// returns the ambient 14 x 14 covariance, singular along the normals of the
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

// One modulus of one row, Eq. 29, weighted by 1 / (sigma_j C_model) read
// through a pointer so the outer loop can update it without rebuilding.
struct ModulusResidual {
  double x, a, y;
  int j;
  const double* weight;
  template <typename T>
  bool operator()(const T* p, T* residual) const {
    const T model = eq29(p[kIndexN], p[kIndexM], p[2 + j], p[2 + 6 + j], T(x), T(a));
    residual[0] = (model - T(y)) * (*weight);
    return true;
  }
};

ParameterVector project(const ParameterVector& p, const Eigen::MatrixXd& C, const Eigen::VectorXd& d) {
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
  // Null-space basis from a full QR of C^T: its last 14 - k columns.
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(C.transpose());
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(kNumModelParameters, kNumModelParameters);
  const Eigen::MatrixXd basis = Q.rightCols(kNumModelParameters - k);

  FitResult res;
  res.n_free = kNumModelParameters - k;
  ParameterVector p = project(start, C, d);

  const std::size_t N = data.rows();
  std::vector<double> weight(N * 6, 0.0);
  struct Block { std::size_t i; int j; };
  std::vector<Block> blocks;

  ceres::Problem::Options popt;
  popt.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popt.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  AffineManifold manifold(basis);
  std::unique_ptr<ceres::LossFunction> loss;
  const double scale = o.loss_scale > 0 ? o.loss_scale : (o.loss == FitLoss::Huber ? 1.345 : 2.385);
  if (o.loss == FitLoss::Huber) loss = std::make_unique<ceres::HuberLoss>(scale);
  if (o.loss == FitLoss::Cauchy) loss = std::make_unique<ceres::CauchyLoss>(scale);
  for (std::size_t i = 0; i < N; ++i)
    for (int j = 0; j < 6; ++j) {
      if (!data.use[j]) continue;
      auto* cost = new ceres::AutoDiffCostFunction<ModulusResidual, 1, kNumModelParameters>(
          new ModulusResidual{data.x[i], data.a[i], data.y[i][j], j, &weight[i * 6 + j]});
      problem.AddResidualBlock(cost, loss.get(), p.data());
      blocks.push_back({i, j});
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

  auto set_weights = [&](const ParameterVector& q) {
    const ModelParameters mp = ModelParameters::from_vector(q);
    for (const auto& b : blocks) {
      const double mu = mp.modulus(static_cast<Modulus>(b.j), data.x[b.i], data.a[b.i]);
      if (!(mu > 0))
        throw NumericalError(data.where[b.i] + ": the model gives " + name(static_cast<Modulus>(b.j)) +
                             " <= 0 during the fit; the relative-error model needs positive moduli");
      weight[b.i * 6 + b.j] = 1.0 / (sigma[b.j] * mu);
    }
  };
  auto covariance = [&](Matrix14* out) {
    ceres::Covariance cov(copt);
    std::vector<std::pair<const double*, const double*>> pairs = {{p.data(), p.data()}};
    if (!cov.Compute(pairs, &problem))
      throw NumericalError("joint fit: the parameters are not identifiable from the selected rows "
                           "(singular Jacobian: too few rows, or no spread in Phi Z_c or a_c)");
    Eigen::Matrix<double, kNumModelParameters, kNumModelParameters, Eigen::RowMajor> m;
    cov.GetCovarianceBlock(p.data(), p.data(), m.data());
    *out = 0.5 * (m + m.transpose());
  };

  Matrix14 cov = Matrix14::Zero();
  bool converged = false;
  double last_dsigma = NAN, last_dp = NAN;  // of the last reweighting, for the message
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
    if (!o.sigma_rel) {
      // Leverages h = w^2 g^T Cov g of every datum, summed per modulus.
      const ModelParameters mp = ModelParameters::from_vector(p);
      std::array<double, 6> lev{};
      for (const auto& b : blocks) {
        const ParameterVector g =
            mp.gradient_parameters(static_cast<Modulus>(b.j), data.x[b.i], data.a[b.i]);
        const double wgt = weight[b.i * 6 + b.j];
        lev[b.j] += wgt * wgt * g.dot(cov * g);
      }
      next = estimate_sigma(data, p, lev, o.loss != FitLoss::None);
    }
    double dsigma = 0, dp = 0;
    for (int j = 0; j < 6; ++j)
      if (data.use[j]) dsigma = std::max(dsigma, std::abs(next[j] / sigma[j] - 1.0));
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
  {
    // Leverage sums per modulus at the optimum: the degrees of freedom the
    // parameters take from each modulus (model-error covariance, fit.cpp).
    const ModelParameters mp = ModelParameters::from_vector(p);
    res.leverage.fill(0.0);
    for (const auto& b : blocks) {
      const ParameterVector g = mp.gradient_parameters(static_cast<Modulus>(b.j), data.x[b.i], data.a[b.i]);
      const double wgt = weight[b.i * 6 + b.j];
      res.leverage[b.j] += wgt * wgt * g.dot(cov * g);
    }
  }

  res.p = p;
  res.cov = cov;
  res.sigma_rel = sigma;
  res.converged = converged;
  res.chi2 = 0;
  {
    const ModelParameters mp = ModelParameters::from_vector(p);
    for (const auto& b : blocks) {
      const double mu = mp.modulus(static_cast<Modulus>(b.j), data.x[b.i], data.a[b.i]);
      res.chi2 += std::pow((data.y[b.i][b.j] - mu) / (sigma[b.j] * mu), 2);
    }
  }
  res.message = converged ? "joint Ceres fit converged (" + std::to_string(res.reweightings) +
                                " reweightings, " + std::to_string(res.iterations) + " Ceres iterations)"
                          : "joint Ceres fit: weights/sigma not converged after " +
                                std::to_string(res.reweightings) + " reweightings (last change: sigma " +
                                std::to_string(last_dsigma) + " relative, needed < 1e-7; parameters " +
                                std::to_string(last_dp) + " standard errors, needed < 1e-6)";
  return res;
}

}  // namespace polyelastic::fit_detail
