#include "polyelastic/dem/fire.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "polyelastic/common/error.hpp"

namespace polyelastic::dem {

void FireOptions::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw ConfigError(std::string("FIRE: ") + what);
  };
  need(n_min >= 0, "n_min must be >= 0");
  need(f_inc >= 1 && std::isfinite(f_inc), "f_inc must be >= 1");
  need(f_dec > 0 && f_dec <= 1, "f_dec must be in (0, 1]");
  need(alpha_start > 0 && alpha_start < 1, "alpha_start must be in (0, 1)");
  need(f_alpha > 0 && f_alpha <= 1, "f_alpha must be in (0, 1]");
  need(max_dt_factor >= 1 && std::isfinite(max_dt_factor), "max_dt_factor must be >= 1");
  need(min_dt_factor > 0 && min_dt_factor <= 1, "min_dt_factor must be in (0, 1]");
}

FireRelaxer::FireRelaxer(Engine& engine, const FireOptions& opt) : engine_(engine), opt_(opt) {
  opt_.validate();
  dt0_ = engine_.dt();
  dt_max_ = std::min(opt_.max_dt_factor * dt0_, engine_.critical_dt());
  dt_min_ = opt_.min_dt_factor * dt0_;
  reset();
  engine_.set_step_hook([this](Engine& e) { after_step(e); });
}

FireRelaxer::~FireRelaxer() {
  engine_.set_step_hook({});
  engine_.set_time_step(dt0_);
}

void FireRelaxer::reset() {
  n_pos_ = 0;
  stats_.alpha = opt_.alpha_start;
  stats_.dt = dt0_;
  engine_.set_time_step(dt0_);
}

void FireRelaxer::restore(const State& s) {
  n_pos_ = s.n_pos;
  stats_.alpha = s.alpha;
  stats_.dt = s.dt;
  engine_.set_time_step(s.dt);
}

void FireRelaxer::after_step(Engine& e) {
  ++stats_.steps;
  const Engine::DofSums d = e.dof_sums();
  double dt = stats_.dt;
  if (d.power > 0) {
    // Steer the velocity towards the force direction at constant speed; each
    // kind of dof with its own norms (|v|/|F| carries units of 1/mass x time).
    const double a = stats_.alpha;
    const double cf = d.ff > 0 ? a * std::sqrt(d.vv / d.ff) : 0.0;
    const double ct = d.tt > 0 ? a * std::sqrt(d.rr / d.tt) : 0.0;
    e.mix_velocities(1 - a, cf, 1 - a, ct);
    if (++n_pos_ > opt_.n_min) {
      dt = std::min(dt * opt_.f_inc, dt_max_);
      stats_.alpha *= opt_.f_alpha;
    }
  } else {
    ++stats_.restarts;
    n_pos_ = 0;
    e.mix_velocities(0, 0, 0, 0);
    stats_.alpha = opt_.alpha_start;
    dt = std::max(dt * opt_.f_dec, dt_min_);
  }
  if (dt != stats_.dt) {
    stats_.dt = dt;
    e.set_time_step(dt);
  }
}

}  // namespace polyelastic::dem
