#pragma once
// Trajectory CSV: one row per probe instance of a (triaxial) DEM run, with the
// microstructure and the elastic moduli measured there. It is the input of the
// fit (`polyelastic fit`) and the output of the DEM campaign; the format is
// documented in docs/formats.md, section "Trajectory CSV".
//
//   # format: polyelastic.trajectory/1
//   # shape: dodecahedron
//   # alpha_t: 0.8
//   # ... (k_n, d_definition, p_over_estar, seed, mu, version)
//   eps_q,eps_z,q_over_p,...,K,sym_residual,xi,inertial_number,method
//   0.0,0.0,0.0,...
//
// Moduli and stresses are over E* = k_n / d (DESIGN.md conventions).
#include <array>
#include <cstddef>
#include <map>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace polyelastic {

inline constexpr const char* kTrajectoryFormat = "polyelastic.trajectory/1";

/// One probe instance. Every column of DESIGN.md "File formats", in file order.
struct TrajectoryRow {
  double eps_q = 0;          ///< deviatoric (shear) strain of the paper's figures
  double eps_z = 0;          ///< axial strain along the compression axis z
  double q_over_p = 0;       ///< stress ratio q / p
  double p_over_estar = 0;   ///< mean stress p / E*
  double phi = 0;            ///< solid fraction
  double z = 0;              ///< coordination number (pairs in contact, non-rattlers)
  double zc = 0;             ///< constraint number, Eq. 12, over the non-rattlers (N_p - n_rattlers)
  long n_simple = 0;         ///< simple contacts N_s
  long n_double = 0;         ///< double contacts N_d
  long n_triple = 0;         ///< triple contacts N_t
  long n_particles = 0;      ///< N_p
  long n_rattlers = 0;       ///< particles removed as rattlers
  double ac = 0;             ///< fabric anisotropy a_c (Eq. 8, weights 1, 2, 3)
  double C11 = 0, C22 = 0, C12 = 0, C23 = 0, C44 = 0, C55 = 0;  ///< TI moduli / E*
  double K = 0;              ///< bulk modulus / E* by Eq. 23
  double sym_residual = 0;   ///< Eq. 6 residual (C22 - C23 - 2 C44) / C44
  double xi = 0;             ///< non-affinity, Eq. 30; NaN when not computed (empty cell)
  double inertial_number = 0;  ///< I = eps_dot d sqrt(rho / p); NaN when not known (empty cell)
  std::string method;        ///< how the moduli were measured: "static", "probe", ...
  /// Eq. 12 as printed, over all N_p particles (rattlers' contacts included):
  /// the count the paper's Table 1 most likely uses (docs/calibrate.md, "Which
  /// particles Z_c counts"). NaN when not known: files written before this
  /// column existed, or producers that do not count it.
  double zc_all = std::numeric_limits<double>::quiet_NaN();
  /// Anisotropy of the normal-force-weighted fabric (Microstructure::af), Eq. 8
  /// applied to sum f_n n n / sum f_n over force-bearing pairs: a_c + a_n to
  /// first order (a_n the normal-force anisotropy). NaN when not known (files
  /// written before this column existed).
  double af = std::numeric_limits<double>::quiet_NaN();

  double phi_zc() const { return phi * zc; }
  /// The six TI moduli C11 C22 C12 C23 C44 C55 in the order of kModulusNames.
  std::array<double, 6> moduli() const { return {C11, C22, C12, C23, C44, C55}; }
};

/// Column names in the order files are written (DESIGN.md).
const std::vector<std::string>& trajectory_columns();

struct Trajectory {
  /// '#' metadata: shape, alpha_t, k_n, d_definition, p_over_estar, seed, mu,
  /// version, format (and any other key a producer adds, kept verbatim).
  std::map<std::string, std::string> metadata;
  std::vector<TrajectoryRow> rows;
  std::vector<std::size_t> row_line;  ///< 1-based line of each row in the file (read only)
  std::string path;                   ///< where it was read from (for messages)

  /// Metadata value, or nullopt.
  std::optional<std::string> meta(const std::string& key) const;
  /// Metadata value parsed as a finite number, nullopt if absent; InputError
  /// (naming the file and the key) if present but not a number.
  std::optional<double> meta_number(const std::string& key) const;
  /// The interparticle friction of the run ('mu' metadata), NaN when absent:
  /// what a friction-slope calibration (Eq. 29', model.hpp) evaluates the run at.
  double friction() const;
  /// "path:line" of row i, for messages.
  std::string where(std::size_t i) const;
};

/// Reads and validates a trajectory file. Every error names the file and the
/// line: unreadable or empty file, missing column, a cell count that differs
/// from the header, a non-numeric or non-finite number (NaN, inf), a count
/// column (n_*) that is not a non-negative integer, n_particles = 0, phi
/// outside (0, 1), a 'format' tag other than polyelastic.trajectory/1.
/// Columns xi and inertial_number may be empty (stored as NaN); zc_all and af
/// may be empty or absent (files written before they existed; NaN); extra
/// columns are ignored.
Trajectory read_trajectory(const std::string& path);
/// Same from text in memory (path used for messages only).
Trajectory parse_trajectory(const std::string& text, const std::string& path);

/// The whole file text: metadata (with 'format' added if missing), header, rows.
std::string trajectory_to_csv(const Trajectory& t);
/// Writes the whole trajectory atomically (write_file_atomic).
void write_trajectory(const std::string& path, const Trajectory& t);

/// Which particles a fit's Z_c counts (Eq. 12): the non-rattlers (column zc,
/// the default) or all N_p particles (column zc_all, the count Table 1 most
/// likely uses; docs/calibrate.md, "Which particles Z_c counts").
enum class ZcCount { NonRattlers, AllParticles };
/// "non-rattlers" or "all" (the names of --zc-count and of the calibration key).
const char* to_string(ZcCount c);
/// Inverse of to_string; ConfigError naming the accepted values otherwise.
ZcCount zc_count_from_string(const std::string& s);
/// t with its zc in the count c: unchanged for NonRattlers; for AllParticles
/// every row's zc is replaced by its zc_all. InputError naming the file and
/// the line of the first row without zc_all (files written before
/// 2026-12-14 have none: their campaigns must be run again to count it).
Trajectory with_zc_count(Trajectory t, ZcCount c);

/// Appends one row to path and flushes, so that an interrupted campaign loses
/// at most the row being written. If the file does not exist (or is empty) the
/// metadata and the header are written first; otherwise its header must be the
/// trajectory header (InputError if not). metadata is ignored for an existing file.
void append_trajectory_row(const std::string& path,
                           const std::map<std::string, std::string>& metadata,
                           const TrajectoryRow& row);

}  // namespace polyelastic
