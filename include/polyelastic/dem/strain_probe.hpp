#pragma once
// Elastic moduli by dynamic strain probes (paper Sect. 4; DESIGN.md "Elastic
// moduli of a packing", method 2): a small homogeneous strain increment is
// applied to a relaxed packing, the packing relaxes at fixed cell, and the
// stress increment read off gives one column of the stiffness,
//     C_{:k} = -(sigma(e_k) - sigma_0) / delta      (paper Eq. 3),
// with sigma compressive positive (engine convention) and e_k the Voigt unit
// strain k (xx yy zz yz zx xy, engineering shear, tension positive, as in
// probe/linear_response.hpp). One probe per Voigt component fills the full
// 6 x 6 matrix. The reference sigma_0 is the unstrained packing relaxed over
// exactly the same time budget with the same drag, so that whatever residual
// motion the budget leaves in the packing is common to both and cancels.
//
// Unlike the linear response, the probe follows the DEM contact law itself:
// contacts at the Coulomb limit slide if the increment pushes them further,
// and the prestress (geometric) stiffness of order p/E* is included.
#include <string>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/elasticity/voigt.hpp"

namespace polyelastic::dem {

struct StrainProbeOptions {
  /// Increment delta (<= 1e-5, paper Sect. 4). Default 1e-7: at p/E* = 1e-4 (N = 1000, mu = 0.3
  /// sticking) the probes differ from the linear response by 0.4 % at 1e-7, 1.8 % at 1e-6 and
  /// 16 % at 1e-5 (contacts open and close: overlaps are only ~p/E* d), bench/RESULTS.md.
  double strain = 1e-7;
  int ramp_steps = 20;        ///< the increment is applied over this many steps
  double drag = 0.1;          ///< viscous drag during the relaxation, per tau
  double relax_time = 1000.0; ///< relaxation budget after the ramp, in tau
  void validate() const;      ///< throws ConfigError
};

struct StrainProbeResult {
  Voigt6 voigt = Voigt6::Zero();  ///< C over E*
  TIModuli ti;                    ///< ti_entries(voigt), over E*
  double sym_residual = 0;        ///< Eq. 6 relative to C44
  double max_ke_ratio = 0;        ///< largest E_kin / E_el left at the end of a probe
  double seconds = 0;             ///< wall time of the 7 runs
  long steps = 0;                 ///< total steps of the 7 runs
};

/// Runs the reference and the six probes on copies of `scene` with engine
/// options `eo` (its drag is replaced by opt.drag). Throws ConfigError for bad
/// options, NumericalError if a run blows up.
StrainProbeResult strain_probe_moduli(const Scene& scene, const EngineOptions& eo,
                                      const StrainProbeOptions& opt = {});

}  // namespace polyelastic::dem
