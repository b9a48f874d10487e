#include "polyelastic/dem/detection.hpp"

namespace polyelastic::dem {

ContactSummary detect(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b,
                      const Pose& pb, std::vector<ContactGeometry>& out, SeparationCache* cache,
                      ContactNormal normal, double merge_length) {
  thread_local std::vector<ContactFeature> feats;
  feats.clear();
  const ContactSummary s = polyhedron_contacts(a, pa, b, pb, feats, cache);
  if (normal == ContactNormal::PerPair) apply_pair_normal(feats);
  apply_point_merge(feats, merge_length);
  for (const ContactFeature& c : feats) {
    ContactGeometry g;
    g.n = {c.normal[0], c.normal[1], c.normal[2]};
    g.overlap = c.overlap;
    g.ri = {c.lever_a[0], c.lever_a[1], c.lever_a[2]};
    g.rj = {c.lever_b[0], c.lever_b[1], c.lever_b[2]};
    g.feature = c.id.key();
    g.weight = c.weight;
    out.push_back(g);
  }
  return s;
}

}  // namespace polyelastic::dem
