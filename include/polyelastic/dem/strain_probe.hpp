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
// Second scheme (ProbeScheme::AxialPaper), the paper's own (Sect. 4, Eqs.
// 4-5; probe/ti_probes.hpp): two stress-controlled probes, an axial
// compression -delta on z with sigma_xx, sigma_yy held and a zx shear +delta,
// then an axial compression on x with sigma_zz, sigma_yy held and an xy shear;
// the held stresses are servo-controlled during the ramp and the relaxation
// (proportional law L_kk = (sigma_kk - sigma0_kk) / (M T), static error zero).
// Each probe has its own reference run with the same servo and no imposed
// strain; the increments are measured from the cell (strain) and the stress,
// and C11 C12 C22 C23 follow by least squares, C44 and C55 from the shears.
// It gives the six TI moduli, not the full matrix (voigt = to_voigt(ti)).
//
// Unlike the linear response, the probe follows the DEM contact law itself:
// contacts at the Coulomb limit slide if the increment pushes them further,
// and the prestress (geometric) stiffness of order p/E* is included.
#include <string>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/elasticity/voigt.hpp"
#include "polyelastic/probe/ti_probes.hpp"

namespace polyelastic::dem {

enum class ProbeScheme {
  PerComponent,  ///< six probes, one per Voigt strain, at fixed cell: the full 6 x 6 matrix
  AxialPaper,    ///< the paper's two stress-controlled probes, Eqs. 4-5: the six TI moduli
};
const char* name(ProbeScheme s);
/// "components" | "paper"; throws ConfigError otherwise.
ProbeScheme probe_scheme_from_name(const std::string& name);

struct StrainProbeOptions {
  ProbeScheme scheme = ProbeScheme::PerComponent;
  /// Increment delta (<= 1e-5, paper Sect. 4). Default 1e-7: at p/E* = 1e-4 (N = 1000, mu = 0.3
  /// sticking) the probes differ from the linear response by 0.4 % at 1e-7, 1.8 % at 1e-6 and
  /// 16 % at 1e-5 (contacts open and close: overlaps are only ~p/E* d), bench/RESULTS.md.
  double strain = 1e-7;
  int ramp_steps = 20;        ///< the increment is applied over this many steps
  double drag = 0.1;          ///< viscous drag during the relaxation, per tau
  double relax_time = 1000.0; ///< relaxation budget after the ramp, in tau
  /// AxialPaper: servo of the held normal stresses, L_kk = (sigma_kk -
  /// sigma0_kk) / (M T), M in E*, T in tau; with M ~ C22 the held axes settle
  /// in ~T. Updated every 10 steps.
  double servo_modulus = 0.5;
  double servo_time = 10.0;
  void validate() const;      ///< throws ConfigError
};

struct StrainProbeResult {
  ProbeScheme scheme = ProbeScheme::PerComponent;
  Voigt6 voigt = Voigt6::Zero();  ///< C over E* (AxialPaper: to_voigt(ti), not a measured matrix)
  TIModuli ti;                    ///< ti_entries(voigt), over E*
  double sym_residual = 0;        ///< Eq. 6 relative to C44
  double max_ke_ratio = 0;        ///< largest E_kin / E_el left at the end of a probe
  double seconds = 0;             ///< wall time of all runs (7, or 4 for AxialPaper)
  long steps = 0;                 ///< total steps of all runs
  /// AxialPaper only: the two measured probes (increments over E*) and the
  /// relative rms residual of the least squares (0 for an exactly TI medium).
  probe::AxialProbe axial_z, axial_x;
  double lsq_residual = 0;
  double max_held_stress = 0;     ///< AxialPaper: largest |held d sigma| / |axial d sigma|
};

/// Runs the probes of opt.scheme (PerComponent: the reference and the six
/// probes; AxialPaper: two references and two probes) on copies of `scene`
/// with engine options `eo` (its drag is replaced by opt.drag). Throws ConfigError for bad
/// options, NumericalError if a run blows up.
StrainProbeResult strain_probe_moduli(const Scene& scene, const EngineOptions& eo,
                                      const StrainProbeOptions& opt = {});

}  // namespace polyelastic::dem
