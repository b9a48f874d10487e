// Calibration campaigns (issue 6): options, presets, and the property the
// campaign is built around: interrupted at any point and resumed, it ends with
// the same trajectories and the same calibration as an uninterrupted run.
// The campaigns here are tiny (N = 100, 5 instances to eps_q = 0.02): the
// physics of the runs is tested in tests/dem, the fit in tests/fit.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <chrono>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "polyelastic/campaign/calibrate.hpp"
#include "polyelastic/campaign/report.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/model/trajectory.hpp"
#include "support/folder_busy.hpp"
#include "support/run_exe.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
namespace fs = std::filesystem;

namespace {

std::string temp_dir(const std::string& name) {
  const std::string d = polyelastic::test::temp_path("calibrate_" + name + "_", "dir");
  fs::remove_all(d);
  return d;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Tiny but complete: three frictions, one held out, two seeds.
CalibrateOptions tiny(const std::string& dir) {
  CalibrateOptions o;
  o.frictions = {0.2, 0.3, 0.4};
  o.holdout = {0.3};
  o.seeds = 2;
  o.scene.particles = 100;
  o.scene.instances = 5;
  o.scene.max_strain = 0.02;
  o.scene.inertial_number = 1e-2;
  o.jobs = 2;
  o.out_dir = dir;
  o.command_line = "test";
  return o;
}

// The calibration without the fit's time stamp and with the folder name
// replaced: everything else (parameters, covariance, diagnostics, row
// selection) must be identical.
std::string comparable_calibration(const std::string& dir) {
  nlohmann::json j = nlohmann::json::parse(slurp(dir + "/calibration.json"));
  j["provenance"].erase("date");
  std::string s = j.dump();
  for (std::size_t p; (p = s.find(dir)) != std::string::npos;) s.replace(p, dir.size(), "DIR");
  return s;
}

// Trajectory rows (metadata name the folder of the packing; the rows do not).
std::string rows_of(const std::string& path) {
  const std::string t = slurp(path);
  const auto h = t.find("\neps_q,");
  return h == std::string::npos ? "" : t.substr(h);
}

}  // namespace

TEST(CalibrateOptions, RejectsWhatCannotRun) {
  CalibrateOptions o = tiny(temp_dir("opts"));
  o.validate();
  {
    // Polyhedral shapes run (dodecahedra of data/shapes), monodisperse only.
    CalibrateOptions b = o;
    b.shape = "dodecahedron";
    b.validate();
    b.scene.merge_length = 0.05;  // merged points (apply_point_merge): polyhedra only, in [0, 0.2]
    b.validate();
    b.scene.merge_length = 0.3;
    EXPECT_THROW(b.validate(), ConfigError);
    b.scene.merge_length = 0;
    b.scene.polydispersity = 0.2;
    try {
      b.validate();
      FAIL() << "polydisperse polyhedra accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("spheres only"), std::string::npos) << e.what();
    }
  }
  {
    CalibrateOptions b = o;
    b.shape = "blob";
    try {
      b.validate();
      FAIL() << "unknown shape accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("blob"), std::string::npos) << e.what();
    }
  }
  auto rejects = [&](auto change, const char* what) {
    CalibrateOptions b = o;
    change(b);
    EXPECT_THROW(b.validate(), ConfigError) << what;
  };
  rejects([](CalibrateOptions& b) { b.holdout = {0.25}; }, "hold-out not among the frictions");
  rejects([](CalibrateOptions& b) { b.holdout = {0.2, 0.3, 0.4}; }, "everything held out");
  rejects([](CalibrateOptions& b) { b.frictions = {0.2, 0.2}; b.holdout.clear(); }, "friction twice");
  rejects([](CalibrateOptions& b) { b.frictions = {-0.1}; b.holdout.clear(); }, "negative friction");
  rejects([](CalibrateOptions& b) { b.seeds = 0; }, "no seed");
  rejects([](CalibrateOptions& b) { b.scene.instances = 2; }, "too few instances");
  rejects([](CalibrateOptions& b) { b.scene.pressure = 0.1; }, "soft beyond the rigid regime");
  rejects([](CalibrateOptions& b) { b.scene.inertial_number = 0.5; }, "not quasi-static");
  rejects([](CalibrateOptions& b) { b.scene.particles = 5; }, "cell too small");
  rejects([](CalibrateOptions& b) { b.out_dir.clear(); }, "no folder");
  EXPECT_THROW(campaign_preset("fast"), ConfigError);
}

TEST(CalibratePresets, PaperPresetIsThePapersScene) {
  // Paper Sects. 3-4: N = 8000, p/E* ~ 4e-6, I < 1e-3, alpha_t = 0.8, 16 instances.
  const Preset p = campaign_preset("paper");
  EXPECT_EQ(p.scene.particles, 8000);
  EXPECT_DOUBLE_EQ(p.scene.pressure, 4e-6);
  EXPECT_DOUBLE_EQ(p.scene.inertial_number, 1e-3);
  EXPECT_DOUBLE_EQ(p.scene.alpha_t, 0.8);
  EXPECT_EQ(p.scene.instances, 16);
  for (const auto& name : preset_names()) {
    CalibrateOptions o;
    o.scene = campaign_preset(name).scene;
    o.seeds = campaign_preset(name).seeds;
    o.out_dir = "x";
    EXPECT_NO_THROW(o.validate()) << name;
  }
}

TEST(Calibrate, InterruptedAndResumedEqualsUninterrupted) {
  // Reference: one uninterrupted campaign.
  const std::string da = temp_dir("a");
  // The status line shows the packings while they are compacted (the first
  // status event is not throttled), and a finished packing leaves it.
  std::map<std::uint64_t, CampaignProgress::Packing> seen;
  bool finished_packing_shown = false;
  std::set<std::uint64_t> finished;
  const auto watch = [&](const CampaignProgress& p) {
    if (p.event == CampaignProgress::Event::kPacking && p.message.find(": converged") != std::string::npos)
      finished.insert(std::stoull(p.message.substr(p.message.find("seed ") + 5)));
    for (const auto& k : p.packings) {
      seen[k.seed] = k;
      if (finished.count(k.seed)) finished_packing_shown = true;
    }
  };
  const CalibrateSummary a = calibrate(tiny(da), watch);
  ASSERT_EQ(a.status, CampaignStatus::kCompleted) << a.message;
  ASSERT_FALSE(seen.empty());
  for (const auto& [seed, k] : seen) {
    EXPECT_TRUE(seed == 1 || seed == 2) << seed;
    EXPECT_GT(k.steps, 0);
    EXPECT_GT(k.phi, 0.2);
    EXPECT_GE(k.phase, 1);
    EXPECT_LE(k.phase, 4);
  }
  EXPECT_EQ(finished.size(), 2u);
  EXPECT_FALSE(finished_packing_shown);
  ASSERT_EQ(a.runs.size(), 6u);
  for (const auto& r : a.runs) {
    EXPECT_EQ(r.status, "done") << r.label;
    EXPECT_EQ(r.rows, 5) << r.label;
    EXPECT_TRUE(fs::exists(da + "/trajectory-" + r.label + ".csv")) << r.label;
  }
  EXPECT_TRUE(fs::exists(da + "/trajectory-mu0.3-seed2.csv"));  // held-out runs are written too
  // The fit used the training frictions only, and said which rows.
  ASSERT_EQ(a.fit.files.size(), 4u);
  for (const auto& f : a.fit.files) {
    EXPECT_EQ(f.path.find("mu0.3"), std::string::npos) << f.path;
    EXPECT_GT(f.n_used, 0u);
    EXPECT_FALSE(f.reason.empty());
  }
  ASSERT_TRUE(a.holdout_validation.has_value());
  EXPECT_EQ(a.holdout_validation->files.size(), 2u);
  // Beside the joint fit, the paper's two-stage fit of the same training
  // rows (the n, m Table 1 reports): what `fit --method two-stage` gives.
  ASSERT_TRUE(a.paper_procedure.has_value()) << a.paper_procedure_note;
  {
    std::vector<Trajectory> train;
    for (const auto& f : a.fit.files) train.push_back(read_trajectory(f.path));
    FitOptions two;
    two.method = FitMethod::TwoStage;
    const Calibration ref = fit_calibration(train, two);
    EXPECT_EQ(a.paper_procedure->params.n, ref.params.n);
    EXPECT_EQ(a.paper_procedure->params.m, ref.params.m);
    EXPECT_NEAR(a.paper_procedure->params.s.K(), 0, 1e-12);  // Eq. 27: K does not depend on a_c
    EXPECT_NE(a.paper_procedure->params.n, a.calibration->params.n);
  }

  // The same campaign stopped three times: twice during the runs (after 3,
  // then 4 more rows were measured over all runs) and once by a "kill" during
  // a measurement (a checkpoint whose row is missing), then resumed.
  const std::string db = temp_dir("b");
  std::atomic<bool> stop{false};
  int rows = 0, limit = 3;
  const auto count_rows = [&](const CampaignProgress& p) {
    if (p.event == CampaignProgress::Event::kRow && ++rows >= limit) stop = true;
  };
  CalibrateOptions ob = tiny(db);
  ob.cancel = &stop;
  const CalibrateSummary b1 = calibrate(ob, count_rows);
  EXPECT_EQ(b1.status, CampaignStatus::kInterrupted);
  EXPECT_FALSE(fs::exists(db + "/calibration.json"));
  stop = false;
  rows = 0;
  limit = 4;
  const CalibrateSummary b2 = calibrate(ob, count_rows);
  EXPECT_EQ(b2.status, CampaignStatus::kInterrupted);
  // Killed while measuring the next instance of a run: its checkpoint is
  // there, its row is not. A run the stop caught in a relaxation is in that
  // state already (checkpoint of instance `rows`); otherwise the last row of
  // a run stopped after it (checkpoint of instance rows - 1) is dropped.
  // Which of the two the stop leaves depends on where the parallel runs are
  // when it is asked, so both are accepted.
  bool killed = false;
  for (const auto& r : b2.runs) {
    const std::string wt = db + "/work/" + r.label + "/trajectory.csv";
    const std::string snap = db + "/work/" + r.label + "/snapshot.txt";
    if (r.status == "done" || !fs::exists(wt) || !fs::exists(snap) || killed) continue;
    const std::string at = dem::read_snapshot(snap).metadata.at("at_instance");
    if (at == std::to_string(r.rows)) {
      killed = true;
      continue;
    }
    if (r.rows < 2 || at != std::to_string(r.rows - 1)) continue;
    std::string t = slurp(wt);
    t.erase(t.rfind('\n', t.size() - 2) + 1);
    std::ofstream(wt, std::ios::binary | std::ios::trunc) << t;
    killed = true;
  }
  EXPECT_TRUE(killed);
  stop = false;
  const CalibrateSummary b3 = calibrate(ob);
  ASSERT_EQ(b3.status, CampaignStatus::kCompleted) << b3.message;
  int resumed = 0;
  for (const auto& r : b3.runs) resumed += r.resumed_from > 0 && r.status == "done";
  EXPECT_GT(resumed, 0);

  for (const auto& r : a.runs) {
    const std::string name = "/trajectory-" + r.label + ".csv";
    EXPECT_EQ(rows_of(da + name), rows_of(db + name)) << name << " differs after the resumes";
  }
  EXPECT_EQ(comparable_calibration(da), comparable_calibration(db));

  // Finished runs are not redone; a folder of another scene is refused.
  const CalibrateSummary b4 = calibrate(ob);
  for (const auto& r : b4.runs) EXPECT_EQ(r.status, "reused") << r.label;
  EXPECT_EQ(comparable_calibration(da), comparable_calibration(db));
  CalibrateOptions other = ob;
  other.scene.instances = 6;
  EXPECT_THROW(calibrate(other), ConfigError);
  fs::remove_all(da);
  fs::remove_all(db);
}

TEST(Calibrate, PackingInterruptedGoesOnFromItsCheckpoint) {
  // A packing is checkpointed (every 500 tau, run_isotropic's exact
  // checkpoints): a campaign stopped while compacting goes on from there
  // and ends with the calibration of one never stopped.
  const std::string dref = temp_dir("pack_ref");
  ASSERT_EQ(calibrate(tiny(dref)).status, CampaignStatus::kCompleted);
  const std::string d = temp_dir("pack_stop");
  std::atomic<bool> stop{false};
  CalibrateOptions o = tiny(d);
  o.jobs = 1;  // seed 1's packing first, alone
  o.cancel = &stop;
  // Stopped once seed 1's packing has written a checkpoint (a watcher on
  // the file: the packing runs ~2000 tau more after its first one).
  const std::string ck = d + "/work/packing-seed1/checkpoint.txt";
  std::thread watcher([&] {
    for (int i = 0; i < 20000 && !fs::exists(ck); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    stop = true;
  });
  const CalibrateSummary first = calibrate(o);
  watcher.join();
  ASSERT_EQ(first.status, CampaignStatus::kInterrupted) << first.message;
  ASSERT_TRUE(fs::exists(ck));
  EXPECT_FALSE(fs::exists(d + "/trajectory-mu0.2-seed1.csv"));
  stop = false;
  std::vector<std::string> lines;
  const CalibrateSummary again = calibrate(o, [&](const CampaignProgress& p) {
    if (p.event == CampaignProgress::Event::kPacking) lines.push_back(p.message);
  });
  ASSERT_EQ(again.status, CampaignStatus::kCompleted) << again.message;
  EXPECT_EQ(std::count_if(lines.begin(), lines.end(),
                          [](const std::string& l) {
                            return l.find("packing seed 1: resumed from its checkpoint at step") != std::string::npos;
                          }),
            1);
  EXPECT_EQ(slurp(d + "/work/packing-seed1/snapshot.txt"), slurp(dref + "/work/packing-seed1/snapshot.txt"));
  for (const auto& r : again.runs)
    EXPECT_EQ(rows_of(d + "/trajectory-" + r.label + ".csv"), rows_of(dref + "/trajectory-" + r.label + ".csv"))
        << r.label;
  EXPECT_EQ(comparable_calibration(d), comparable_calibration(dref));
  fs::remove_all(dref);
  fs::remove_all(d);
}

TEST(Calibrate, MoreSeedsOnAFinishedCampaignRunOnlyTheNewOnes) {
  // A user who wants a second packing after the first campaign reruns it with
  // --seeds 2: the seed-1 packing and runs are reused, only seed 2 is
  // simulated, and the result is the campaign that had asked for 2 seeds.
  const std::string dfresh = temp_dir("seeds_fresh");
  const CalibrateSummary fresh = calibrate(tiny(dfresh));
  ASSERT_EQ(fresh.status, CampaignStatus::kCompleted) << fresh.message;

  const std::string d = temp_dir("seeds_more");
  CalibrateOptions one = tiny(d);
  one.seeds = 1;
  const CalibrateSummary first = calibrate(one);
  ASSERT_EQ(first.status, CampaignStatus::kCompleted) << first.message;
  ASSERT_EQ(first.runs.size(), 3u);
  const std::string seed1_rows = rows_of(d + "/trajectory-mu0.2-seed1.csv");

  const CalibrateSummary more = calibrate(tiny(d));
  ASSERT_EQ(more.status, CampaignStatus::kCompleted) << more.message;
  ASSERT_EQ(more.runs.size(), 6u);
  int reused = 0, done = 0;
  for (const auto& r : more.runs) {
    if (r.seed == 1) {
      EXPECT_EQ(r.status, "reused") << r.label;
      ++reused;
    } else {
      EXPECT_EQ(r.status, "done") << r.label;
      ++done;
    }
  }
  EXPECT_EQ(reused, 3);
  EXPECT_EQ(done, 3);
  EXPECT_EQ(rows_of(d + "/trajectory-mu0.2-seed1.csv"), seed1_rows);
  for (const auto& r : fresh.runs) {
    const std::string name = "/trajectory-" + r.label + ".csv";
    EXPECT_EQ(rows_of(dfresh + name), rows_of(d + name)) << name;
  }
  EXPECT_EQ(comparable_calibration(dfresh), comparable_calibration(d));
  fs::remove_all(dfresh);
  fs::remove_all(d);
}

// --friction-slope on a finished campaign shipped without its packings
// (work/ removed, as data/campaigns): nothing is simulated again, the refit
// carries t (Eq. 29'), and the held-out friction is validated at its mu.
TEST(Calibrate, FrictionSlopeRefitsAFinishedCampaignWithoutItsPackings) {
  const std::string d = temp_dir("slope");
  const CalibrateSummary plain = calibrate(tiny(d));
  ASSERT_TRUE(fs::exists(d + "/work"));
  // A sphere campaign's manifest holds no merge length (only polyhedra merge),
  // so that the sphere campaigns made before merging was the default resume.
  EXPECT_FALSE(nlohmann::json::parse(slurp(d + "/campaign.json")).at("scene").contains("merge_length"));
  fs::remove_all(d + "/work");
  ASSERT_EQ(plain.status, CampaignStatus::kCompleted) << plain.message;
  ASSERT_TRUE(plain.calibration.has_value());
  EXPECT_FALSE(plain.calibration->params.friction_dependent());
  CalibrateOptions o = tiny(d);
  o.fit.friction_slope = true;
  const CalibrateSummary slope = calibrate(o);
  ASSERT_EQ(slope.status, CampaignStatus::kCompleted) << slope.message;
  for (const auto& r : slope.runs) EXPECT_EQ(r.status, "reused") << r.label;
  EXPECT_FALSE(fs::exists(d + "/work/packing-seed1/snapshot.txt"));  // no packing was made again
  ASSERT_TRUE(slope.calibration.has_value());
  EXPECT_TRUE(slope.calibration->params.friction_dependent());
  const Calibration back = read_calibration(d + "/calibration.json");
  EXPECT_EQ(back.params.to_vector(), slope.calibration->params.to_vector());
  // The held-out mu = 0.3 rows were inverted with their friction.
  ASSERT_TRUE(slope.holdout_validation.has_value());
  EXPECT_GT(slope.holdout_validation->pre_peak.n_inverted, 0u);
  fs::remove_all(d);
}

// Polyhedra merge near-coincident points by default since 2026-12-24
// (dem::kDefaultMergeLength). A polyhedral campaign made before, with one
// spring per point (here the shipped dodecahedra's manifest), is not resumed
// with the new default: the runs would mix two contact laws. The refusal
// names the option that resumes it, before anything is written.
TEST(Calibrate, PolyhedralCampaignMadeBeforeMergingWasTheDefaultNamesItsMergeLength) {
  const std::string d = temp_dir("merge_default");
  fs::create_directories(d);
  fs::copy_file(std::string(POLYELASTIC_SOURCE_DIR) + "/data/campaigns/dodecahedra-N150x8/campaign.json",
                d + "/campaign.json");
  CalibrateOptions o;
  o.shape = "dodecahedron";
  o.preset = "quick-poly";
  const Preset pre = campaign_preset("quick-poly");
  o.scene = pre.scene;
  o.seeds = pre.seeds;
  o.frictions = {0.1, 0.2, 0.3, 0.4};
  o.holdout = {0.2};
  o.out_dir = d;
  o.command_line = "test";
  ASSERT_EQ(o.scene.merge_length, dem::kDefaultMergeLength);
  try {
    calibrate(o);
    FAIL() << "a one-spring-per-point campaign resumed with merged points";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("merge_length = (none)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--merge-length 0"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(d + "/work/packing-seed1"));
  fs::remove_all(d);
}

TEST(Calibrate, SkipFailedFitsWithoutARunThatFailsOnEveryRerun) {
  // A run whose loading fails (here: a checkpoint edited so that two spheres
  // overlap by 0.7 d, beyond the engine's overlap guard) fails again on every
  // rerun, as a physical failure does (the runs are deterministic). Without
  // --skip-failed the campaign stops before the fit and says how to go on;
  // with it, the fit and the validation leave the run out and say which.
  const std::string d = temp_dir("skipfail");
  std::atomic<bool> stop{false};
  int rows = 0;
  CalibrateOptions o = tiny(d);
  o.jobs = 1;
  o.cancel = &stop;
  const auto count_rows = [&](const CampaignProgress& p) {
    if (p.event == CampaignProgress::Event::kRow && ++rows >= 2) stop = true;
  };
  const CalibrateSummary first = calibrate(o, count_rows);
  ASSERT_EQ(first.status, CampaignStatus::kInterrupted);
  std::string broken;
  for (const auto& r : first.runs) {
    const std::string label = r.label;
    const std::string snap = d + "/work/" + label + "/snapshot.txt";
    if (r.held_out || r.status != "interrupted" || !fs::exists(snap) || !broken.empty()) continue;
    dem::Snapshot sn = dem::read_snapshot(snap);
    auto& x = sn.scene.particles.x;
    for (int k = 0; k < 3; ++k) x[3 + k] = x[k] + (k == 0 ? 0.3 : 0.0);
    dem::write_snapshot(snap, sn);
    broken = label;
  }
  ASSERT_FALSE(broken.empty()) << "no run had a checkpoint to edit";
  stop = false;
  const CalibrateSummary failed = calibrate(o);
  EXPECT_EQ(failed.status, CampaignStatus::kRunFailed);
  EXPECT_NE(failed.message.find("--skip-failed"), std::string::npos) << failed.message;
  EXPECT_FALSE(fs::exists(d + "/calibration.json"));
  const CalibrateSummary again = calibrate(o);  // deterministic: the same failure
  EXPECT_EQ(again.status, CampaignStatus::kRunFailed);

  o.skip_failed_runs = true;
  const CalibrateSummary s = calibrate(o);
  ASSERT_EQ(s.status, CampaignStatus::kCompleted) << s.message;
  EXPECT_NE(s.message.find(broken), std::string::npos) << s.message;
  for (const auto& f : s.fit.files) EXPECT_EQ(f.path.find(broken), std::string::npos) << f.path;
  const nlohmann::json prov = nlohmann::json::parse(s.calibration->provenance_json);
  ASSERT_EQ(prov.at("campaign").at("runs_failed").size(), 1u);
  EXPECT_EQ(prov.at("campaign").at("runs_failed")[0].at("label"), broken);
  EXPECT_FALSE(prov.at("campaign").at("runs_failed")[0].at("message").get<std::string>().empty());
  fs::remove_all(d);
}

TEST(Calibrate, APackingNotStaticWithinItsStepLimitFailsItsRunsOnly) {
  // Seed 1's campaign first; then a second seed whose compaction is cut at
  // 300 steps (a gas, far from static). Its runs fail, seed 1's are kept; a
  // rerun reports the failure from the kept snapshot without compacting
  // again; with skip_failed_runs the fit goes on without seed 2.
  const std::string d = temp_dir("packfail");
  CalibrateOptions o = tiny(d);
  o.seeds = 1;
  ASSERT_EQ(calibrate(o).status, CampaignStatus::kCompleted);
  o.seeds = 2;
  o.packing_max_steps = 300;
  const CalibrateSummary failed = calibrate(o);
  EXPECT_EQ(failed.status, CampaignStatus::kRunFailed) << failed.message;
  EXPECT_NE(failed.message.find("--skip-failed"), std::string::npos) << failed.message;
  for (const auto& r : failed.runs) {
    if (r.seed == 1) {
      EXPECT_EQ(r.status, "reused") << r.label;
    } else {
      EXPECT_EQ(r.status, "failed") << r.label;
      EXPECT_NE(r.message.find("packing seed 2"), std::string::npos) << r.message;
    }
  }
  EXPECT_FALSE(fs::exists(d + "/work/packing-seed2/checkpoint.txt"));
  std::vector<std::string> lines;
  const CalibrateSummary again = calibrate(o, [&](const CampaignProgress& p) {
    if (p.event == CampaignProgress::Event::kPacking) lines.push_back(p.message);
  });
  EXPECT_EQ(again.status, CampaignStatus::kRunFailed);
  // Seed 1 reused, seed 2's failure from before (in either order: two jobs).
  ASSERT_EQ(lines.size(), 2u);
  const auto seed2 = std::find_if(lines.begin(), lines.end(),
                                  [](const std::string& l) { return l.find("packing seed 2") != std::string::npos; });
  ASSERT_NE(seed2, lines.end());
  EXPECT_NE(seed2->find("an earlier call"), std::string::npos) << *seed2;
  EXPECT_EQ(seed2->find("isotropic compaction"), std::string::npos) << *seed2;

  o.skip_failed_runs = true;
  const CalibrateSummary s = calibrate(o);
  ASSERT_EQ(s.status, CampaignStatus::kCompleted) << s.message;
  for (const auto& f : s.fit.files) EXPECT_EQ(f.path.find("seed2"), std::string::npos) << f.path;
  const nlohmann::json prov = nlohmann::json::parse(s.calibration->provenance_json);
  EXPECT_EQ(prov.at("campaign").at("runs_failed").size(), 3u);  // the three frictions of seed 2
  fs::remove_all(d);
}

TEST(Calibrate, FailedFitKeepsTheTimeAndTheRerunFits) {
  // The fit capped at one reweighting cannot converge: the campaign throws,
  // writes no calibration, but its manifest keeps the time spent, and the
  // same campaign with the default fit reuses every run and adds to it.
  const std::string d = temp_dir("fitfail");
  CalibrateOptions o = tiny(d);
  o.fit.max_reweightings = 1;
  EXPECT_THROW(calibrate(o), NumericalError);
  EXPECT_FALSE(fs::exists(d + "/calibration.json"));
  const nlohmann::json failed = nlohmann::json::parse(slurp(d + "/campaign.json"));
  EXPECT_EQ(failed.at("status"), "error");
  const double spent = failed.at("timing").at("cumulative_seconds").get<double>();
  EXPECT_GT(spent, 0.0);
  o.fit = FitOptions{};
  const CalibrateSummary again = calibrate(o);
  ASSERT_EQ(again.status, CampaignStatus::kCompleted) << again.message;
  for (const auto& r : again.runs) EXPECT_EQ(r.status, "reused") << r.label;
  EXPECT_GE(again.cumulative_seconds, spent);
  fs::remove_all(d);
}

// A second call on a folder that another process works on stops before it
// writes anything (folder_lock.hpp); here the "other process" is a lock held
// by the test itself, which flock treats the same way.
TEST(Calibrate, FolderInUseByAnotherCallIsRefused) {
  test::expect_folder_busy("calibrate", [](const std::string& dir) {
    try {
      calibrate(tiny(dir));
    } catch (const FolderBusyError&) {
      EXPECT_FALSE(fs::exists(dir + "/campaign.json"));  // nothing written
      EXPECT_TRUE(fs::is_empty(dir + "/work"));
      throw;
    }
  });
}

TEST(CalibrateCli, UnsupportedShapeAndHelp) {
  const auto bad = test::run_exe("calibrate --shape blob --out " + temp_dir("cli"));
  EXPECT_EQ(bad.status, 2) << bad.err;
  EXPECT_NE(bad.err.find("blob"), std::string::npos) << bad.err;
  const auto help = test::run_exe("calibrate --help");
  EXPECT_EQ(help.status, 0);
  for (const char* word : {"--preset", "--holdout", "--jobs", "--frictions", "resumes", "trajectory-mu"})
    EXPECT_NE(help.out.find(word), std::string::npos) << word;
}

TEST(Calibrate, ShapePluralsInMessages) {
  EXPECT_EQ(shape_plural("sphere"), "spheres");
  EXPECT_EQ(shape_plural("dodecahedron"), "dodecahedra");
  EXPECT_EQ(shape_plural("icosahedron"), "icosahedra");
  EXPECT_EQ(shape_plural("cube"), "cubes");
}

TEST(Report, TwoTinyCampaignsAgainstTheLargerOne) {
  // `polyelastic report` on two real (tiny) campaigns: N = 100 and N = 150,
  // the larger the reference, validated on the reference's held-out runs.
  const std::string da = temp_dir("report_a"), db = temp_dir("report_b");
  ASSERT_EQ(calibrate(tiny(da)).status, CampaignStatus::kCompleted);
  CalibrateOptions ob = tiny(db);
  ob.scene.particles = 150;
  ASSERT_EQ(calibrate(ob).status, CampaignStatus::kCompleted);

  ReportOptions ro;
  ro.campaigns = {db, da};  // the table orders them by fidelity, not by argument
  ro.reference = db;
  const ReportSummary s = error_vs_runtime(ro);
  ASSERT_EQ(s.rows.size(), 2u);
  const ReportRow &a = s.rows[0], &b = s.rows[1];
  EXPECT_EQ(a.particles, 100);
  EXPECT_EQ(b.particles, 150);
  EXPECT_FALSE(a.is_reference);
  EXPECT_TRUE(b.is_reference);
  EXPECT_GT(a.wall_seconds, 0);
  EXPECT_GT(b.wall_seconds, 0);
  // The parameter errors are those of the two calibration files.
  const Calibration ca = read_calibration(da + "/calibration.json"), cb = read_calibration(db + "/calibration.json");
  EXPECT_NEAR(a.n_rel, std::abs(ca.params.n - cb.params.n) / std::abs(cb.params.n), 1e-12);
  EXPECT_NEAR(a.m_rel, std::abs(ca.params.m - cb.params.m) / std::abs(cb.params.m), 1e-12);
  EXPECT_EQ(b.n_rel, 0);
  EXPECT_EQ(b.moduli_rms_vs_reference, 0);
  // Default common rows: the reference's held-out runs (mu = 0.3, two seeds),
  // their pre-peak rows, inverted by both calibrations.
  ASSERT_EQ(s.trajectories.size(), 2u);
  std::size_t pre = 0;
  for (const auto& t : s.trajectories) pre += select_rows(read_trajectory(t), FitOptions{}).n_used;
  EXPECT_EQ(a.inversion.n_inverted, pre);
  EXPECT_EQ(b.inversion.n_inverted, pre);
  // The common rows come from N = 150 packings: at least as large as both
  // campaigns', so the "N >= own" coverage is over all of them.
  EXPECT_EQ(a.inversion_own_size.n_inverted, pre);
  EXPECT_EQ(a.inversion_own_size.zc_covered, a.inversion.zc_covered);
  EXPECT_EQ(b.inversion_own_size.ac_covered, b.inversion.ac_covered);
  const std::string md = report_markdown(s, "polyelastic report --campaign A B");
  EXPECT_NE(md.find("# Error against run time: calibration campaigns of spheres"), std::string::npos) << md;
  EXPECT_NE(md.find(fs::path(da).filename().string() + " |"), std::string::npos);
  EXPECT_NE(md.find(fs::path(db).filename().string() + " **ref**"), std::string::npos);
  EXPECT_NE(md.find("polyelastic report --campaign A B"), std::string::npos);
  EXPECT_NE(md.find("Z_c cov., N ≥ own"), std::string::npos);

  // With the N = 100 campaign's own held-out runs as the common rows, the
  // N = 150 reference has no row from a packing as large as its own.
  ro.trajectories = {da + "/trajectory-mu0.3-seed1.csv"};
  const ReportSummary s2 = error_vs_runtime(ro);
  for (const auto& r : s2.rows) {
    if (r.particles == 150) {
      EXPECT_EQ(r.inversion_own_size.n_inverted, 0u);
    } else {
      EXPECT_EQ(r.inversion_own_size.n_inverted, r.inversion.n_inverted);
    }
  }
  EXPECT_NE(report_markdown(s2, "x").find("| – | – |"), std::string::npos);

  // Z_c counted over all particles (--zc-count all): a report of one
  // all-particle and one non-rattler (default) calibration would compare
  // conventions, not fidelities, and is refused; with both in the
  // all-particle count the moduli are compared at the rows' zc_all.
  EXPECT_EQ(s.zc_count, ZcCount::NonRattlers);
  ro.trajectories.clear();
  auto refit = [&](const std::string& dir, ZcCount count) {
    std::vector<Trajectory> train;
    for (const char* mu : {"0.2", "0.4"})
      for (int seed : {1, 2})
        train.push_back(read_trajectory(dir + "/trajectory-mu" + mu + "-seed" + std::to_string(seed) + ".csv"));
    FitOptions fo;
    fo.zc_count = count;
    write_calibration(dir + "/calibration.json", fit_calibration(train, fo));
  };
  refit(db, ZcCount::AllParticles);
  try {
    (void)error_vs_runtime(ro);
    ADD_FAILURE() << "a report of two Z_c counts";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), da + "/calibration.json");
    EXPECT_NE(std::string(e.what()).find("--zc-count"), std::string::npos) << e.what();
  }
  refit(da, ZcCount::AllParticles);
  const ReportSummary s3 = error_vs_runtime(ro);
  EXPECT_EQ(s3.zc_count, ZcCount::AllParticles);
  EXPECT_NE(report_markdown(s3, "x").find("Z_c counted over all particles (zc_all)"), std::string::npos);
  const Calibration a3 = read_calibration(da + "/calibration.json"), b3 = read_calibration(db + "/calibration.json");
  double ss = 0;
  std::size_t nn = 0;
  bool differs = false;  // rattlers: zc_all < zc somewhere, or the check is empty
  for (const auto& path : s3.trajectories) {
    const Trajectory t = read_trajectory(path);
    const FileSelection fsel = select_rows(t, FitOptions{});
    for (std::size_t i = 0; i < t.rows.size(); ++i) {
      if (!fsel.used[i]) continue;
      const TrajectoryRow& row = t.rows[i];
      differs = differs || row.zc_all < row.zc;
      const double x = row.phi * row.zc_all;
      for (std::size_t j = 0; j < kNumTIModuli; ++j) {
        const Modulus id = static_cast<Modulus>(j);
        const double c = a3.params.modulus(id, x, row.ac, 0.0), c0 = b3.params.modulus(id, x, row.ac, 0.0);
        ss += (c - c0) * (c - c0) / (c0 * c0);
        ++nn;
      }
    }
  }
  EXPECT_TRUE(differs);
  const ReportRow& a_all = s3.rows[0].particles == 100 ? s3.rows[0] : s3.rows[1];
  EXPECT_NEAR(a_all.moduli_rms_vs_reference, std::sqrt(ss / static_cast<double>(nn)), 1e-12);
  EXPECT_NEAR(a_all.n_rel, std::abs(a3.params.n - b3.params.n) / std::abs(b3.params.n), 1e-12);

  // A folder that is not a campaign is refused.
  ro.campaigns = {da, temp_dir("report_none")};
  ro.reference = da;
  EXPECT_THROW(error_vs_runtime(ro), InputError);
  fs::remove_all(da);
  fs::remove_all(db);
}
