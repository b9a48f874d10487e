#include "polyelastic/elasticity/emt.hpp"

#include <cmath>
#include <memory>
#include <string>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_integration.h>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

TIModuli emt_moduli_reduced(double at, double ac) {
  // Paper Eq. 20 (longitudinal and off-diagonal) and Eq. 21 (shear).
  TIModuli t;
  t.C11 = (3 + 2 * at) / 15 + (24 + 4 * at) / 105 * ac;
  t.C22 = (3 + 2 * at) / 15 - (12 + 2 * at) / 105 * ac;
  t.C12 = (1 - at) * (1.0 / 15 + 2.0 / 105 * ac);
  t.C23 = (1 - at) * (1.0 / 15 - 4.0 / 105 * ac);
  t.C55 = (2 + 3 * at + (4 + 3 * at) / 7 * ac) / 30;
  t.C44 = (2 + 3 * at - (8 + 6 * at) / 7 * ac) / 30;
  return t;
}

TIModuli emt_r(double at) {
  // Table 1, EMT expression row: r_ij = 9 x (a_c-independent part of Eqs. 20-21).
  return TIModuli{(9 + 6 * at) / 5,  (9 + 6 * at) / 5,  (3 - 3 * at) / 5,
                  (3 - 3 * at) / 5,  (6 + 9 * at) / 10, (6 + 9 * at) / 10};
}

TIModuli emt_s(double at) {
  // Table 1, EMT expression row: s_ij = 9 x (a_c slope of Eqs. 20-21).
  return TIModuli{(72 + 12 * at) / 35,  -(36 + 6 * at) / 35, (6 - 6 * at) / 35,
                  -(12 - 12 * at) / 35, -(12 + 9 * at) / 35, (12 + 9 * at) / 70};
}

double emt_m(double mean_l2_over_d2, double vp_over_d3) {
  if (!(vp_over_d3 > 0) || !std::isfinite(vp_over_d3))
    throw ConfigError("emt_m: particle volume V_p/d^3 must be positive and finite");
  if (!(mean_l2_over_d2 > 0) || !std::isfinite(mean_l2_over_d2))
    throw ConfigError("emt_m: <l^2>/d^2 must be positive and finite");
  return mean_l2_over_d2 / (18.0 * vp_over_d3);  // Eq. 26
}

double emt_m_spheres() { return emt_m(1.0, kSphereVolumeOverD3); }

EmtRow emt_row(double alpha_t, double mean_l2_over_d2, double vp_over_d3) {
  if (!(alpha_t >= 0 && alpha_t <= 1))
    throw ConfigError("emt_row: alpha_t = k_t/k_n must lie in [0, 1]");
  EmtRow row;
  row.alpha_t = alpha_t;
  row.mean_l2_over_d2 = mean_l2_over_d2;
  row.vp_over_d3 = vp_over_d3;
  row.r = emt_r(alpha_t);
  row.s = emt_s(alpha_t);
  row.n = 0.0;  // Eq. 25: K^EMT = m E* Phi Z_c has no intercept
  row.m = emt_m(mean_l2_over_d2, vp_over_d3);
  return row;
}

namespace {

struct Integrand {
  double alpha_t, a_c;
  int I, J;
  double theta;  // outer variable, set before the inner integral
};

// Unit strain tensor of Voigt component I with engineering shear (gamma = 1).
Eigen::Matrix3d basis(int I) {
  Eigen::Matrix3d e = Eigen::Matrix3d::Zero();
  switch (I) {
    case kXX: e(0, 0) = 1; break;
    case kYY: e(1, 1) = 1; break;
    case kZZ: e(2, 2) = 1; break;
    case kYZ: e(1, 2) = e(2, 1) = 0.5; break;
    case kZX: e(2, 0) = e(0, 2) = 0.5; break;
    case kXY: e(0, 1) = e(1, 0) = 0.5; break;
  }
  return e;
}

// Second derivative of the contact energy density of Eq. 18 in e_I, e_J at one
// orientation, weighted by P(Omega) of Eq. 10 and the sin(theta) of dOmega.
// The normal part k_n (n.E n)^2 is Eq. 19's first line; the two tangential
// lines together are |E n|^2 - (n.E n)^2.
double inner(double phi, void* p) {
  const auto* s = static_cast<const Integrand*>(p);
  const double st = std::sin(s->theta), ct = std::cos(s->theta);
  const Eigen::Vector3d n(st * std::cos(phi), st * std::sin(phi), ct);  // theta from z = axis 1
  const Eigen::Vector3d bi = basis(s->I) * n, bj = basis(s->J) * n;
  const double ai = n.dot(bi), aj = n.dot(bj);
  const double w = (1.0 + s->a_c * (3 * ct * ct - 1)) / (4 * M_PI) * st;
  return w * (ai * aj + s->alpha_t * (bi.dot(bj) - ai * aj));
}

struct Outer {
  Integrand* in;
  gsl_integration_workspace* ws;
  double tol;
  int status = GSL_SUCCESS;  // first failure of an inner (phi) integral
};

double outer(double theta, void* p) {
  auto* o = static_cast<Outer*>(p);
  o->in->theta = theta;
  gsl_function f{&inner, o->in};
  double r = 0, err = 0;
  // The inner status cannot be returned through GSL; it is kept and checked
  // after the outer integral so that an inaccurate phi integral is not hidden.
  const int status =
      gsl_integration_qag(&f, 0, 2 * M_PI, o->tol, o->tol, 1000, GSL_INTEG_GAUSS61, o->ws, &r, &err);
  if (status != GSL_SUCCESS && o->status == GSL_SUCCESS) o->status = status;
  return r;
}

struct WorkspaceDeleter {
  void operator()(gsl_integration_workspace* w) const { gsl_integration_workspace_free(w); }
};
using Workspace = std::unique_ptr<gsl_integration_workspace, WorkspaceDeleter>;

}  // namespace

Voigt6 emt_voigt_by_quadrature(double alpha_t, double a_c, double tol) {
  if (!(tol > 0)) throw ConfigError("emt_voigt_by_quadrature: tolerance must be positive");
  // Errors are reported through return codes below. Note that this sets GSL's
  // process-wide handler; the default one would abort().
  gsl_set_error_handler_off();
  const Workspace wi(gsl_integration_workspace_alloc(1000));
  const Workspace wo(gsl_integration_workspace_alloc(1000));
  if (!wi || !wo) throw NumericalError("EMT quadrature: cannot allocate GSL workspaces");
  Voigt6 v;
  for (int I = 0; I < 6; ++I)
    for (int J = I; J < 6; ++J) {
      Integrand in{alpha_t, a_c, I, J, 0};
      Outer o{&in, wi.get(), tol, GSL_SUCCESS};
      gsl_function f{&outer, &o};
      double r = 0, err = 0;
      int status =
          gsl_integration_qag(&f, 0, M_PI, tol, tol, 1000, GSL_INTEG_GAUSS61, wo.get(), &r, &err);
      if (status == GSL_SUCCESS) status = o.status;
      if (status != GSL_SUCCESS)
        throw NumericalError(std::string("EMT quadrature failed for Voigt entry (") +
                             std::to_string(I) + ", " + std::to_string(J) +
                             "): " + gsl_strerror(status));
      v(I, J) = v(J, I) = r;
    }
  return v;
}

}  // namespace polyelastic
