#include "polyelastic/inverse/trend.hpp"

#include <cmath>
#include <map>

#include <gsl/gsl_cdf.h>

namespace polyelastic {

namespace {

TrendSummary summarize(const std::string& specimen, const std::string& quantity, const std::string& variable,
                       const std::vector<double>& t, const std::vector<double>& y, const std::vector<double>& s) {
  TrendSummary ts;
  ts.specimen = specimen;
  ts.quantity = quantity;
  ts.variable = variable;
  ts.n = static_cast<int>(y.size());
  ts.first = y.front();
  ts.last = y.back();
  double sw = 0, swy = 0, swt = 0;
  for (std::size_t i = 0; i < y.size(); ++i) {
    const double w = 1.0 / (s[i] * s[i]);
    sw += w;
    swy += w * y[i];
    swt += w * t[i];
  }
  ts.mean = swy / sw;
  ts.mean_sigma = 1.0 / std::sqrt(sw);
  const double tbar = swt / sw;
  double chi2 = 0, stt = 0, sty = 0;
  for (std::size_t i = 0; i < y.size(); ++i) {
    const double w = 1.0 / (s[i] * s[i]);
    chi2 += w * (y[i] - ts.mean) * (y[i] - ts.mean);
    stt += w * (t[i] - tbar) * (t[i] - tbar);
    sty += w * (t[i] - tbar) * (y[i] - ts.mean);
  }
  ts.chi2_constant = chi2;
  ts.dof = ts.n - 1;
  ts.p_constant = gsl_cdf_chisq_Q(chi2, ts.dof);
  if (stt > 0) {
    ts.slope = sty / stt;
    ts.slope_sigma = 1.0 / std::sqrt(stt);
  }
  return ts;
}

}  // namespace

std::vector<TrendSummary> summarize_trends(const std::vector<Measurement>& ms,
                                           const std::vector<InverseResult>& rs) {
  // Specimens in order of first appearance.
  std::vector<std::string> order;
  std::map<std::string, std::vector<std::size_t>> rows;
  for (std::size_t i = 0; i < ms.size() && i < rs.size(); ++i) {
    if (ms[i].specimen.empty()) continue;
    auto [it, fresh] = rows.emplace(ms[i].specimen, std::vector<std::size_t>{});
    if (fresh) order.push_back(ms[i].specimen);
    it->second.push_back(i);
  }
  std::vector<TrendSummary> out;
  for (const auto& sp : order) {
    const auto& idx = rows[sp];
    bool all_p = true, all_phi = true;
    for (auto i : idx) {
      all_p = all_p && (ms[i].pressure == ms[i].pressure);
      all_phi = all_phi && rs[i].zc.available;
    }
    const std::string variable = all_p ? "p" : "row";
    auto collect = [&](const char* quantity, auto get) {
      std::vector<double> t, y, s;
      for (std::size_t k = 0; k < idx.size(); ++k) {
        const auto& r = rs[idx[k]];
        if (r.status != InverseStatus::kConverged) continue;
        const Estimate& e = get(r);
        if (!e.available || !(e.sigma > 0)) continue;
        t.push_back(all_p ? ms[idx[k]].pressure : static_cast<double>(k + 1));
        y.push_back(e.value);
        s.push_back(e.sigma);
      }
      if (y.size() >= 2) out.push_back(summarize(sp, quantity, variable, t, y, s));
    };
    if (all_phi)
      collect("zc", [](const InverseResult& r) -> const Estimate& { return r.zc; });
    else
      collect("phi_zc", [](const InverseResult& r) -> const Estimate& { return r.phi_zc; });
    collect("ac", [](const InverseResult& r) -> const Estimate& { return r.ac; });
  }
  return out;
}

}  // namespace polyelastic
