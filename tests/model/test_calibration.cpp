// Calibration JSON (schema polyelastic.calibration/1): exact round trip, and
// every validation error names the file and the key.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>

#include <Eigen/Eigenvalues>
#include <nlohmann/json.hpp>

#include "polyelastic/common/error.hpp"
#include "polyelastic/model/calibration.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
using nlohmann::json;

namespace {

using CovMatrix = Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>;
using Cov14 = Eigen::Matrix<double, kNumEq29Parameters, kNumEq29Parameters>;
constexpr int kN14 = kNumEq29Parameters;

// A covariance of Eq. 29's 14 parameters (no friction slope: the t rows and
// columns are zero), positive definite on them, with very different scales
// per parameter (as a real fit has) and non-trivial correlations.
CovMatrix embed14(const Cov14& c) {
  CovMatrix C = CovMatrix::Zero();
  C.topLeftCorner(kN14, kN14) = c;
  return C;
}
Cov14 covariance14() {
  Cov14 A;
  for (int i = 0; i < kN14; ++i)
    for (int k = 0; k < kN14; ++k)
      A(i, k) = std::sin(1.0 + 3.7 * i + 1.3 * k * k) * (i == k ? 3.0 : 1.0);
  Cov14 C = A * A.transpose() * 1e-4;
  for (int i = 0; i < kN14; ++i) {
    const double scale = 1.0 + 0.5 * i;  // s entries vary more than n, m
    C.row(i) *= scale;
    C.col(i) *= scale;
  }
  // Exactly symmetric (the product above may differ in the last bit across
  // the diagonal; the reader symmetrizes, which would change such bits).
  return Cov14(0.5 * (C + C.transpose()));
}
CovMatrix full_covariance() { return embed14(covariance14()); }

Calibration full_calibration() {
  Calibration c;
  c.shape = "dodecahedron";
  c.alpha_t = 0.7;
  c.estar_definition = "k_n/d, d = diameter of the sphere of equal volume";
  c.params.n = -0.3781234567890123;
  c.params.m = 0.1451;
  c.params.r = TIModuli{2.617, 2.542, 0.225, 0.213, 1.132, 1.0 / 3.0};
  c.params.s = TIModuli{4.151, -3.258, 0.387, 0.1, -1.694, 0.5e-17};
  c.covariance = full_covariance();
  c.fit.method = "ceres-joint";
  c.fit.chi2 = 123.456;
  c.fit.dof = 370;
  c.fit.rms = 0.0123;
  c.fit.n_points = 384;
  c.fit.n_instances = 64;
  c.fit.phi_zc_min = 3.1;
  c.fit.phi_zc_max = 7.81;
  c.fit.ac_min = 0.01;
  c.fit.ac_max = 0.45;
  c.fit.frictions = {0.1, 0.2, 0.3, 0.4};
  c.fit.constraints = true;
  c.fit.s_K_zero = true;
  c.fit.loss = "huber";
  c.published = true;
  c.provenance_json = R"({"command":"polyelastic fit a.csv","nested":{"seeds":[1,2,3]}})";
  return c;
}

json valid_json() { return json::parse(calibration_to_json(full_calibration())); }

std::string temp_path(const std::string& name) {
  return polyelastic::test::temp_path("cal_", name);
}

// Parses `text` as file "cal.json" and expects an InputError naming the file
// and containing `fragment` (typically "key 'r.C44'").
void expect_text_error(const std::string& text, const std::string& fragment) {
  try {
    (void)parse_calibration(text, "cal.json");
    ADD_FAILURE() << "no error; expected one containing \"" << fragment << "\"";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.file(), "cal.json");
    EXPECT_EQ(what.rfind("cal.json", 0), 0u) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << "message: " << what;
  }
}
void expect_input_error(const json& j, const std::string& fragment) {
  expect_text_error(j.dump(2), fragment);
}

}  // namespace

TEST(Calibration, RoundTripKeepsEveryFieldExactly) {
  const Calibration c = full_calibration();
  const std::string path = temp_path("roundtrip.json");
  write_calibration(path, c);
  const Calibration b = read_calibration(path);
  std::remove(path.c_str());

  EXPECT_EQ(b.shape, c.shape);
  EXPECT_EQ(b.alpha_t, c.alpha_t);
  EXPECT_EQ(b.estar_definition, c.estar_definition);
  EXPECT_EQ(b.params.to_vector(), c.params.to_vector());  // bit-exact (17 digits)
  ASSERT_TRUE(b.covariance.has_value());
  EXPECT_EQ(*b.covariance, *c.covariance);
  EXPECT_EQ(b.fit.method, c.fit.method);
  EXPECT_EQ(b.fit.chi2, c.fit.chi2);
  EXPECT_EQ(b.fit.dof, c.fit.dof);
  EXPECT_EQ(b.fit.rms, c.fit.rms);
  EXPECT_EQ(b.fit.n_points, c.fit.n_points);
  EXPECT_EQ(b.fit.n_instances, c.fit.n_instances);
  EXPECT_EQ(b.fit.phi_zc_min, c.fit.phi_zc_min);
  EXPECT_EQ(b.fit.phi_zc_max, c.fit.phi_zc_max);
  EXPECT_EQ(b.fit.ac_min, c.fit.ac_min);
  EXPECT_EQ(b.fit.ac_max, c.fit.ac_max);
  EXPECT_EQ(b.fit.frictions, c.fit.frictions);
  EXPECT_EQ(b.fit.constraints, c.fit.constraints);
  EXPECT_EQ(b.fit.s_K_zero, c.fit.s_K_zero);
  EXPECT_EQ(b.fit.loss, c.fit.loss);
  EXPECT_EQ(b.published, c.published);
  EXPECT_EQ(json::parse(b.provenance_json), json::parse(c.provenance_json));
  // and writing again gives the same text
  EXPECT_EQ(calibration_to_json(b), calibration_to_json(c));
}

TEST(Calibration, NullCovarianceAndNoFitStatisticsRoundTrip) {
  Calibration c = full_calibration();
  c.covariance.reset();
  c.fit = FitDiagnostics{};
  c.fit.method = "published";
  c.fit.phi_zc_min = 2.4;
  c.fit.phi_zc_max = 3.84;
  c.fit.ac_max = 0.5;
  const json j = json::parse(calibration_to_json(c));
  EXPECT_TRUE(j.at("covariance").is_null());
  // No data behind the values: the fit statistics are null, not a made-up 0.
  for (const char* k : {"chi2", "dof", "rms", "n_points", "n_instances"})
    EXPECT_TRUE(j.at("fit").at(k).is_null()) << k;
  const Calibration b = parse_calibration(j.dump(), "x.json");
  EXPECT_FALSE(b.covariance.has_value());
  EXPECT_EQ(b.fit.n_points, 0);
  EXPECT_EQ(b.fit.phi_zc_max, 3.84);
}

TEST(Calibration, CovarianceInAnyOrderIsStoredInParameterNamesOrder) {
  json j = valid_json();
  const CovMatrix C = full_covariance();
  const auto& names = parameter_names();
  // reverse the order
  json order = json::array(), mat = json::array();
  for (int i = kN14 - 1; i >= 0; --i) {
    order.push_back(names[i]);
    json row = json::array();
    for (int k = kN14 - 1; k >= 0; --k) row.push_back(C(i, k));
    mat.push_back(row);
  }
  j["covariance"] = {{"order", order}, {"matrix", mat}};
  const Calibration b = parse_calibration(j.dump(), "x.json");
  EXPECT_EQ(*b.covariance, C);
}

// Semi-definite is accepted: a constrained fit (here the Eq. 23 gauge sum_w s
// = 0 projected out) and a parameter held fixed (zero row) are valid.
TEST(Calibration, SingularCovarianceOfConstrainedFitIsAccepted) {
  const Cov14 C = covariance14();
  Eigen::Matrix<double, kN14, 1> g = Eigen::Matrix<double, kN14, 1>::Zero();
  g[8] = 1.0 / 9;   // s_C11
  g[9] = 2.0 / 9;   // s_C22
  g[10] = 4.0 / 9;  // s_C12
  g[11] = 2.0 / 9;  // s_C23
  const Cov14 P = Cov14::Identity() - g * g.transpose() / g.squaredNorm();
  Cov14 S = P * C * P;
  S = 0.5 * (S + S.transpose());
  Eigen::SelfAdjointEigenSolver<Cov14> es(S);
  EXPECT_LT(std::abs(es.eigenvalues()[0]), 1e-15);  // genuinely singular
  Calibration c = full_calibration();
  c.covariance = embed14(S);
  EXPECT_NO_THROW((void)parse_calibration(calibration_to_json(c), "x.json"));

  CovMatrix F = embed14(C);  // parameter n held fixed
  F.row(0).setZero();
  F.col(0).setZero();
  c.covariance = F;
  const Calibration b = parse_calibration(calibration_to_json(c), "x.json");
  EXPECT_EQ((*b.covariance)(0, 0), 0.0);
}

TEST(Calibration, InvalidJsonNamesFileAndLine) {
  std::string text = valid_json().dump(2);
  const std::size_t pos = text.find("\"shape\"");
  text.insert(pos, "oops ");
  const std::size_t line = 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(pos), '\n'));
  try {
    (void)parse_calibration(text, "cal.json");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), line);
    EXPECT_EQ(std::string(e.what()).rfind("cal.json:" + std::to_string(line) + ": invalid JSON", 0), 0u) << e.what();
  }
  expect_text_error("", "invalid JSON");
  expect_text_error("{\"schema\": \"polyelastic.calibration/1\",}", "invalid JSON");
  expect_text_error("[1, 2]", "expected a JSON object");
}

TEST(Calibration, UnknownOrMissingSchema) {
  json j = valid_json();
  j["schema"] = "polyelastic.calibration/2";
  expect_input_error(j, "key 'schema': 'polyelastic.calibration/2' is not polyelastic.calibration/1");
  j["schema"] = 1;
  expect_input_error(j, "key 'schema': expected a string");
  j.erase("schema");
  expect_input_error(j, "key 'schema': missing");
}

TEST(Calibration, EachMissingRequiredKeyIsNamed) {
  for (const char* key : {"shape", "alpha_t", "n", "m", "r", "s", "covariance", "fit", "provenance"}) {
    SCOPED_TRACE(key);
    json j = valid_json();
    j.erase(key);
    expect_input_error(j, std::string("key '") + key + "': missing");
  }
  for (const char* sub : {"r", "s"})
    for (const char* mod : {"C11", "C22", "C12", "C23", "C44", "C55"}) {
      SCOPED_TRACE(std::string(sub) + "." + mod);
      json j = valid_json();
      j[sub].erase(mod);
      expect_input_error(j, std::string("key '") + sub + "." + mod + "': missing");
    }
  for (const char* key : {"method", "phi_zc_range", "ac_range"}) {
    SCOPED_TRACE(key);
    json j = valid_json();
    j["fit"].erase(key);
    expect_input_error(j, std::string("key 'fit.") + key + "': missing");
  }
  for (const char* key : {"order", "matrix"}) {
    SCOPED_TRACE(key);
    json j = valid_json();
    j["covariance"].erase(key);
    expect_input_error(j, std::string("key 'covariance.") + key + "': missing");
  }
  // Optional keys really are optional.
  json j = valid_json();
  for (const char* key : {"estar_definition", "published"}) j.erase(key);
  for (const char* key : {"chi2", "dof", "rms", "n_points", "n_instances", "frictions", "constraints", "s_K_zero", "loss"})
    j["fit"].erase(key);
  const Calibration c = parse_calibration(j.dump(), "x.json");
  EXPECT_FALSE(c.published);
  EXPECT_EQ(c.fit.loss, "none");
  // Without the key, s_K = 0 is known only for two-stage fits and constraints
  // (joint fits written before 2026-12-15 left it free).
  EXPECT_FALSE(c.fit.s_K_zero);
  j["fit"]["method"] = "two-stage";
  EXPECT_TRUE(parse_calibration(j.dump(), "x.json").fit.s_K_zero);
}

TEST(Calibration, WrongTypesAreNamed) {
  struct Case {
    json::json_pointer ptr;
    json value;
    std::string fragment;
  };
  const std::vector<Case> cases = {
      {json::json_pointer("/shape"), 3, "key 'shape': expected a string, found number"},
      {json::json_pointer("/alpha_t"), "0.8", "key 'alpha_t': expected a number, found string"},
      {json::json_pointer("/n"), true, "key 'n': expected a number, found boolean"},
      {json::json_pointer("/m"), nullptr, "key 'm': expected a number, found null"},
      {json::json_pointer("/r"), json::array({1, 2, 3, 4, 5, 6}), "key 'r': expected an object"},
      {json::json_pointer("/s/C44"), "-1.694", "key 's.C44': expected a number, found string"},
      {json::json_pointer("/covariance"), 5, "key 'covariance': expected null or an object"},
      {json::json_pointer("/covariance/matrix/3/4"), "x", "key 'covariance.matrix[3][4]': expected a number"},
      {json::json_pointer("/fit"), "ceres", "key 'fit': expected an object"},
      {json::json_pointer("/fit/method"), 1, "key 'fit.method': expected a string"},
      {json::json_pointer("/fit/dof"), 3.5, "key 'fit.dof': expected a non-negative integer"},
      {json::json_pointer("/fit/n_points"), -1, "key 'fit.n_points': expected a non-negative integer"},
      {json::json_pointer("/fit/chi2"), "12", "key 'fit.chi2': expected a number"},
      {json::json_pointer("/fit/phi_zc_range"), 3.0, "key 'fit.phi_zc_range': expected [min, max]"},
      {json::json_pointer("/fit/ac_range"), json::array({0.0}), "key 'fit.ac_range': expected [min, max]"},
      {json::json_pointer("/fit/ac_range/1"), "0.4", "key 'fit.ac_range[1]': expected a number"},
      {json::json_pointer("/fit/frictions/2"), "0.3", "key 'fit.frictions[2]': expected a number"},
      {json::json_pointer("/fit/constraints"), "yes", "key 'fit.constraints': expected true or false"},
      {json::json_pointer("/fit/s_K_zero"), 1, "key 'fit.s_K_zero': expected true or false"},
      {json::json_pointer("/fit/loss"), false, "key 'fit.loss': expected a string"},
      {json::json_pointer("/published"), 1, "key 'published': expected true or false"},
      {json::json_pointer("/provenance"), json::array(), "key 'provenance': expected an object"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.ptr.to_string());
    json j = valid_json();
    j[c.ptr] = c.value;
    expect_input_error(j, c.fragment);
  }
}

// JSON has no NaN or infinity: a writer that tried would produce a string,
// null or an overflowing literal. All are refused with the key (or, for the
// literal, as invalid JSON with the file).
TEST(Calibration, NonFiniteNumbers) {
  json j = valid_json();
  j["m"] = "NaN";
  expect_input_error(j, "key 'm': expected a number, found string");
  j = valid_json();
  j["r"]["C11"] = "inf";
  expect_input_error(j, "key 'r.C11': expected a number, found string");

  std::string text = valid_json().dump(2);
  const std::string needle = "\"alpha_t\": 0.7";
  ASSERT_NE(text.find(needle), std::string::npos);
  text.replace(text.find(needle), needle.size(), "\"alpha_t\": 1e999");
  expect_text_error(text, "invalid JSON");
  expect_text_error(text, "overflow");
  text = valid_json().dump(2);
  const std::string n_needle = "\"n\": -0.3781234567890123";
  ASSERT_NE(text.find(n_needle), std::string::npos) << text;
  text.replace(text.find(n_needle), n_needle.size(), "\"n\": -1e999");
  expect_text_error(text, "overflow");
}

TEST(Calibration, UnknownKeysAreRefused) {
  json j = valid_json();
  j["r"]["C66"] = 1.0;
  expect_input_error(j, "key 'r.C66': unknown modulus");
  j = valid_json();
  j["s"]["K"] = 0.0;
  expect_input_error(j, "key 's.K': K has r = 1, s = 0");
  j = valid_json();
  j["alpha"] = 0.8;  // a typo must not be silently ignored
  expect_input_error(j, "key 'alpha': unknown key");
  j = valid_json();
  j["fit"]["phi_zc_rang"] = {1, 2};
  expect_input_error(j, "key 'fit.phi_zc_rang': unknown key");
  j = valid_json();
  j["covariance"]["sigma"] = 1;
  expect_input_error(j, "key 'covariance.sigma': unknown key");
  j = valid_json();
  j["covariance"]["order"][3] = "r_C33";
  expect_input_error(j, "key 'covariance.order': unknown parameter 'r_C33'");
  j = valid_json();
  j["covariance"]["order"][3] = "n";
  expect_input_error(j, "key 'covariance.order': parameter 'n' twice");
}

TEST(Calibration, DuplicateKeysAreRefused) {
  std::string text = valid_json().dump(2);
  text.insert(text.find("\"shape\""), "\"m\": 0.2,\n  ");
  expect_text_error(text, "key 'm': appears twice");
  text = valid_json().dump(2);
  text.insert(text.find("\"C12\""), "\"C44\": 9, ");  // first occurrence: in "r"
  expect_text_error(text, "key 'r.C44': appears twice");
}

TEST(Calibration, ValuesOutOfRange) {
  json j = valid_json();
  j["alpha_t"] = 1.5;
  expect_input_error(j, "key 'alpha_t': must lie in [0, 1]");
  j = valid_json();
  j["m"] = 0.0;
  expect_input_error(j, "key 'm': must be positive");
  j = valid_json();
  j["fit"]["ac_range"] = {0.0, 2.6};  // 5 (F1 - F2)/2 cannot exceed 5/2
  expect_input_error(j, "key 'fit.ac_range': outside [-1.25");
  j["fit"]["ac_range"] = {-1.3, 0.5};
  expect_input_error(j, "key 'fit.ac_range': outside [-1.25");
  j["fit"]["ac_range"] = {-0.02, 1.2};  // beyond Eq. 10's P >= 0, but a possible fabric: accepted
  EXPECT_NO_THROW((void)parse_calibration(j.dump(), "x.json"));
  j = valid_json();
  j = valid_json();
  j["fit"]["phi_zc_range"] = {5.0, 3.0};
  expect_input_error(j, "key 'fit.phi_zc_range': min > max");
  j = valid_json();
  j["fit"]["frictions"][0] = -0.1;
  expect_input_error(j, "key 'fit.frictions[0]': friction must be >= 0");
  j = valid_json();
  j["shape"] = "";
  expect_input_error(j, "key 'shape': empty");
}

TEST(Calibration, CovarianceShapeErrors) {
  json j = valid_json();
  j["covariance"]["matrix"].erase(13);
  expect_input_error(j, "key 'covariance.matrix': expected a 14 x 14 array, found 13 rows");
  j = valid_json();
  j["covariance"]["matrix"][5].erase(0);
  expect_input_error(j, "key 'covariance.matrix': row 5 is not an array of 14 numbers");
  j = valid_json();
  j["covariance"]["order"].erase(0);
  expect_input_error(j, "key 'covariance.order': expected an array of the 14 parameter names");
}

// A friction slope (Eq. 29'): "t" and a 20 x 20 covariance over all of
// parameter_names(); without "t" the covariance is Eq. 29's 14 x 14, and the
// two cannot be mixed.
TEST(Calibration, FrictionSlopeRoundTripsWithItsCovariance) {
  Calibration c = full_calibration();
  c.params.t = TIModuli{4.4, -3.7, 1.7, -0.03, -1.7, -1.1};
  // Positive definite on all 20, with t correlated to the rest (as a fit's t and s are).
  CovMatrix A;
  for (int i = 0; i < kNumModelParameters; ++i)
    for (int k = 0; k < kNumModelParameters; ++k)
      A(i, k) = std::sin(1.0 + 3.7 * i + 1.3 * k * k) * (i == k ? 3.0 : 1.0);
  CovMatrix C = A * A.transpose() * 1e-4;
  C = CovMatrix(0.5 * (C + C.transpose()));
  c.covariance = C;
  const std::string text = calibration_to_json(c);
  const Calibration b = parse_calibration(text, "x.json");
  EXPECT_EQ(b.params.to_vector(), c.params.to_vector());
  EXPECT_EQ(*b.covariance, C);
  json j = json::parse(text);
  EXPECT_EQ(j["covariance"]["order"].size(), static_cast<std::size_t>(kNumModelParameters));
  // "t" removed, its covariance kept: refused, naming the parameter.
  json no_t = j;
  no_t.erase("t");
  expect_input_error(no_t, "expected an array of the 14 parameter names");
  // "t" added to a file whose covariance has 14 parameters: refused.
  json j14 = valid_json();
  j14["t"] = j["t"];
  expect_input_error(j14, "expected an array of the 20 parameter names");
  // A t_* name in a 14-parameter covariance without "t": refused.
  json swapped = valid_json();
  swapped["covariance"]["order"][13] = "t_C55";
  expect_input_error(swapped, "parameter 't_C55' without \"t\" in the file");
}

TEST(Calibration, CovarianceNotSymmetric) {
  json j = valid_json();
  const double v = j["covariance"]["matrix"][2][7].get<double>();
  j["covariance"]["matrix"][2][7] = v * 1.01 + 1e-6;
  expect_input_error(j, "key 'covariance.matrix': not symmetric: entries (r_C11, r_C55) and (r_C55, r_C11)");
  // rounding-level asymmetry (as from a %.17g round trip of a computed matrix) is fine
  j = valid_json();
  j["covariance"]["matrix"][2][7] = v * (1 + 1e-13);
  EXPECT_NO_THROW((void)parse_calibration(j.dump(), "x.json"));
}

TEST(Calibration, CovarianceNotPositiveSemiDefinite) {
  // Negative variance.
  json j = valid_json();
  j["covariance"]["matrix"][1][1] = -1e-6;
  expect_input_error(j, "key 'covariance.matrix': negative variance of m");
  // All variances positive, but a correlation > 1 between n and m: indefinite.
  j = valid_json();
  for (int i = 0; i < kN14; ++i)
    for (int k = 0; k < kN14; ++k) j["covariance"]["matrix"][i][k] = (i == k) ? 1.0 : 0.0;
  j["covariance"]["matrix"][0][1] = 1.5;
  j["covariance"]["matrix"][1][0] = 1.5;
  expect_input_error(j, "key 'covariance.matrix': not positive semi-definite");
  expect_input_error(j, "direction mostly along");
  // A covariance that is definite on a 13-dim subspace and slightly negative
  // on the last: eigenvalue -1e-3 of the correlation matrix.
  Cov14 C = covariance14();
  Eigen::SelfAdjointEigenSolver<Cov14> es(C);
  auto vals = es.eigenvalues();
  vals[0] = -1e-3 * vals.maxCoeff();
  const Cov14 Bad = es.eigenvectors() * vals.asDiagonal() * es.eigenvectors().transpose();
  Calibration c = full_calibration();
  c.covariance = embed14(Bad);
  EXPECT_THROW((void)calibration_to_json(c), NumericalError);  // refused on write as well
  // A zero variance with a non-zero covariance entry.
  j = valid_json();
  for (int k = 0; k < kN14; ++k) {
    j["covariance"]["matrix"][4][k] = 0.0;
    j["covariance"]["matrix"][k][4] = 0.0;
  }
  j["covariance"]["matrix"][4][6] = 1e-9;
  j["covariance"]["matrix"][6][4] = 1e-9;
  expect_input_error(j, "entry (r_C12, r_C44) is non-zero although one of the two variances is zero");
  // All zero: that would claim exact parameters; unknown is null.
  j = valid_json();
  for (auto& row : j["covariance"]["matrix"])
    for (auto& x : row) x = 0.0;
  expect_input_error(j, "all variances are zero; write null");
}

TEST(Calibration, FileErrors) {
  const std::string missing = temp_path("does-not-exist.json");
  try {
    (void)read_calibration(missing);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), missing);
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos);
  }
  // read_calibration reports the path it was given
  const std::string bad = temp_path("bad.json");
  {
    std::ofstream f(bad);
    f << "{\n  \"schema\": \"polyelastic.calibration/1\"\n}\n";
  }
  try {
    (void)read_calibration(bad);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), bad);
    EXPECT_NE(std::string(e.what()).find("key 'shape': missing"), std::string::npos) << e.what();
  }
  std::remove(bad.c_str());
}

// Nothing unreadable is ever written: a NaN parameter is refused before the
// file is touched.
TEST(Calibration, WriteRefusesNonFiniteValuesAndLeavesNoFile) {
  Calibration c = full_calibration();
  c.params.s.C23 = std::numeric_limits<double>::quiet_NaN();
  const std::string path = temp_path("nan.json");
  std::remove(path.c_str());
  try {
    write_calibration(path, c);
    ADD_FAILURE() << "no error";
  } catch (const NumericalError& e) {
    EXPECT_NE(std::string(e.what()).find("key 's.C23'"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::ifstream(path).good());
  c = full_calibration();
  c.provenance_json = "[1]";
  EXPECT_THROW((void)calibration_to_json(c), ConfigError);
}

// The growth of the model error with a_c (ModelErrorCovariance::ac_beta):
// written and read back exactly, 0 for files without the key, refused below 0.
TEST(Calibration, ModelErrorGrowthRoundTripsAndIsChecked) {
  Calibration c = full_calibration();
  ModelErrorCovariance me;
  me.matrix = Eigen::Matrix<double, 6, 6>(Eigen::Matrix<double, 6, 1>::Constant(0.01).asDiagonal());
  me.n_rows = 50;
  me.ac_beta = 12.345678901234567;
  c.model_error = me;
  const Calibration b = parse_calibration(calibration_to_json(c), "cal.json");
  ASSERT_TRUE(b.model_error.has_value());
  EXPECT_EQ(b.model_error->ac_beta, me.ac_beta);
  EXPECT_DOUBLE_EQ(b.model_error->shape_factor(0.5), 1 + me.ac_beta * 0.25);
  EXPECT_DOUBLE_EQ(b.model_error->common_factor(0.5, 0.3), 1 + me.ac_beta * 0.25);  // the scalar law
  EXPECT_TRUE(b.model_error->scalar_growth());
  EXPECT_NE(b.model_error->growth_text().find("a_c^2"), std::string::npos);

  json j = json::parse(calibration_to_json(c));
  j["model_error"].erase("ac_beta");  // files written before the key existed
  const Calibration old = parse_calibration(j.dump(), "cal.json");
  EXPECT_EQ(old.model_error->ac_beta, 0.0);
  EXPECT_EQ(old.model_error->growth_text(), "");
  j["model_error"]["ac_beta"] = -1.0;
  expect_input_error(j, "key 'model_error.ac_beta': must be >= 0");
  j["model_error"]["ac_beta"] = "big";
  expect_input_error(j, "model_error.ac_beta");
}

// The common mode's own law (ModelErrorCovariance: S = s_c P + s_d (I - P)):
// written and read back exactly; S R S is what the definition says; files
// without the keys read as the scalar law; bad values are refused.
TEST(Calibration, ModelErrorCommonModeLawRoundTripsAndIsChecked) {
  Calibration c = full_calibration();
  ModelErrorCovariance me;
  Eigen::Matrix<double, 6, 6> R;
  for (int j = 0; j < 6; ++j)
    for (int k = 0; k < 6; ++k) R(j, k) = 1e-3 * (j == k ? 2.0 + j : 0.5);
  me.matrix = R;
  me.ac_beta = 8.5;
  me.ac_beta_common = 1.25;
  me.k_gamma = 0.8125;
  me.k_ref = 0.367;
  me.k_min = 0.1625;
  me.k_max = 0.775;
  c.model_error = me;
  const Calibration b = parse_calibration(calibration_to_json(c), "cal.json");
  EXPECT_EQ(b.model_error->k_min, 0.1625);
  EXPECT_EQ(b.model_error->k_max, 0.775);
  // Not extrapolated beyond the fitted K: clamped to [k_min, k_max].
  EXPECT_EQ(b.model_error->common_factor(0.2, 1e-9), b.model_error->common_factor(0.2, 0.1625));
  EXPECT_EQ(b.model_error->common_factor(0.2, 5.0), b.model_error->common_factor(0.2, 0.775));
  EXPECT_GT(b.model_error->common_factor(0.2, 0.2), b.model_error->common_factor(0.2, 0.3));
  ASSERT_TRUE(b.model_error.has_value());
  EXPECT_EQ(b.model_error->beta_common(), 1.25);
  EXPECT_EQ(b.model_error->k_gamma, 0.8125);
  EXPECT_EQ(b.model_error->k_ref, 0.367);
  EXPECT_FALSE(b.model_error->scalar_growth());
  EXPECT_NE(b.model_error->growth_text().find("common-mode"), std::string::npos);

  // S R S from the definition: the common mode u (unit, equal weights) scaled by
  // s_c, everything orthogonal to it by s_d.
  const double a = 0.3, K = 0.2;
  const double sc2 = (1 + 1.25 * a * a) * std::pow(0.367 / K, 2 * 0.8125), sd2 = 1 + 8.5 * a * a;
  const Eigen::Matrix<double, 6, 1> u = Eigen::Matrix<double, 6, 1>::Constant(1 / std::sqrt(6.0));
  const Eigen::Matrix<double, 6, 6> P = u * u.transpose();
  const Eigen::Matrix<double, 6, 6> I = Eigen::Matrix<double, 6, 6>::Identity();
  const Eigen::Matrix<double, 6, 6> S = std::sqrt(sc2) * P + std::sqrt(sd2) * (I - P);
  EXPECT_LT((b.model_error->growth(a, K) - S).norm(), 1e-12 * S.norm());
  EXPECT_LT((b.model_error->covariance_at(a, K) - S * R * S).norm(), 1e-12 * (S * R * S).norm());
  // S^-1 is growth_matrix(1/s_c^2, 1/s_d^2): what the fit whitens its rows with.
  const Eigen::Matrix<double, 6, 6> Sinv =
      ModelErrorCovariance::growth_matrix(1 / sc2, 1 / sd2, {true, true, true, true, true, true});
  EXPECT_LT((S * Sinv - I).norm(), 1e-12);
  // A modulus R does not have (not fitted) is outside the common mode.
  Eigen::Matrix<double, 6, 6> R5 = R;
  R5.row(3).setZero();
  R5.col(3).setZero();
  ModelErrorCovariance m5 = *b.model_error;
  m5.matrix = R5;
  const Eigen::Matrix<double, 6, 6> S5 = m5.growth(a, K);
  EXPECT_EQ(S5.row(3).norm(), 0.0);
  Eigen::Matrix<double, 6, 1> u5 = Eigen::Matrix<double, 6, 1>::Constant(1 / std::sqrt(5.0));
  u5[3] = 0;
  EXPECT_LT((S5 * u5 - std::sqrt(sc2) * u5).norm(), 1e-12);

  json j = json::parse(calibration_to_json(c));
  j["model_error"].erase("ac_beta_common");  // a file with the scalar law's beta for the common mode
  EXPECT_EQ(parse_calibration(j.dump(), "cal.json").model_error->beta_common(), 8.5);
  j["model_error"]["k_gamma"] = 1.5;
  expect_input_error(j, "key 'model_error.k_gamma': must be in [0, 1]");
  j["model_error"]["k_gamma"] = 0.5;
  j["model_error"]["k_ref"] = 0.0;
  expect_input_error(j, "key 'model_error.k_ref': must be > 0");
  j["model_error"].erase("k_ref");
  expect_input_error(j, "model_error.k_ref");
  j["model_error"]["k_ref"] = 0.3;
  j["model_error"]["k_max"] = 0.1;
  expect_input_error(j, "key 'model_error.k_max': must be >= k_min");
  j["model_error"]["k_max"] = 0.775;
  j["model_error"]["ac_beta_common"] = -2.0;
  expect_input_error(j, "key 'model_error.ac_beta_common': must be >= 0");
}
