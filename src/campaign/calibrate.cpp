#include "json_file.hpp"
#include "polyelastic/campaign/calibrate.hpp"
#include "polyelastic/campaign/stability.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <ctime>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/common/folder_lock.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/dem/triaxial.hpp"
#include "polyelastic/interop/packing_files.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic {

namespace fs = std::filesystem;

namespace {

constexpr const char* kCampaignSchema = "polyelastic.campaign/1";

bool is_sphere(const std::string& shape) { return shape == "sphere"; }

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Packings are checkpointed every this many tau, as `simulate isotropic` by
// default: 5000 steps of the base step apart, against which one snapshot
// write and one neighbour-list build per checkpoint are negligible.
constexpr double kPackingCheckpointTau = 500;

// Thrown from the engine's callbacks when the campaign is cancelled: the
// protocols unwind, leaving on disk what a kill would leave.
struct Cancelled {};

}  // namespace

const std::vector<std::string>& preset_names() {
  static const std::vector<std::string> names = {"quick", "quick-poly", "standard", "paper"};
  return names;
}

Preset campaign_preset(const std::string& name) {
  Preset p;
  CampaignScene& s = p.scene;
  if (name == "quick") {
    // Sized to finish for spheres (4 frictions) in well under 15 min on the
    // shared 2-core machine (measured: README, "calibrate"). Three packings of
    // 500 rather than one of 1000 at the same cost: independent runs give a
    // held-out friction ~50 pre-peak rows to test the interval coverage on.
    // I = 3e-3 instead of 1e-3: every instance is relaxed to a static state
    // before it is measured, so the moduli-microstructure relation the fit
    // needs does not hinge on the loading rate; eps_q up to 0.12 covers the
    // rise to the peak of q/p (eps_q ~ 0.05-0.1 for spheres) with 24
    // instances, most of them pre-peak (the rows the fit uses).
    s.particles = 500;
    s.pressure = 1e-4;
    s.inertial_number = 3e-3;
    s.instances = 24;
    s.max_strain = 0.12;
    p.seeds = 3;
  } else if (name == "quick-poly") {
    // Polyhedra cost ~40 contact points per pair and a smaller time step
    // (polyhedron_dt_limit_tau): the quick scene with N = 150. Eight packings,
    // not one: each small packing has its own offset from Eq. 29, and the
    // intervals of a new sample are right only when the fit has seen enough
    // of them (docs/calibrate.md, "A packing the fit has not seen": a packing
    // left out is covered at 78 % / 81 % with three packings, 91 % / 92 %
    // with eight; one packing cannot measure the spread at all). Cost for
    // dodecahedra: 63 min on 2 cores here (README, "calibrate").
    // Instances relax for at most 1000 tau, not 5000: every dodecahedra
    // campaign measured (docs/error-vs-runtime-dodecahedra.md) ran so; 36 of
    // the 768 instances of the N = 150 x 8 campaign, most on the plateau of
    // q/p, were measured at that limit, not static (stderr says which).
    s.particles = 150;
    s.pressure = 1e-4;
    s.inertial_number = 3e-3;
    s.instances = 24;
    s.max_strain = 0.12;
    s.relax_max_time = 1000;
    p.seeds = 8;
  } else if (name == "standard") {
    // The paper's loading (I < 1e-3, eps_q to 0.3, 16 instances) on packings
    // of 1000 at p/E* = 1e-4 (the DEM acceptance runs), two seeds.
    s.particles = 1000;
    s.pressure = 1e-4;
    s.inertial_number = 1e-3;
    s.instances = 16;
    s.max_strain = 0.3;
    p.seeds = 2;
  } else if (name == "paper") {
    // Paper Sects. 3-4: N = 8000, p/E* ~ 4e-6, I < 1e-3, alpha_t = 0.8, 16 instances.
    s.particles = 8000;
    s.pressure = 4e-6;
    s.inertial_number = 1e-3;
    s.instances = 16;
    s.max_strain = 0.3;
    p.seeds = 1;
  } else {
    throw ConfigError("--preset '" + name + "': expected quick, quick-poly, standard or paper");
  }
  s.alpha_t = 0.8;
  return p;
}

const char* to_string(CampaignStatus s) {
  switch (s) {
    case CampaignStatus::kCompleted: return "completed";
    case CampaignStatus::kInterrupted: return "interrupted";
    case CampaignStatus::kRunFailed: return "run failed";
  }
  return "unknown";
}

std::string shape_plural(const std::string& shape) {
  const std::string hedron = "hedron";
  if (shape.size() > hedron.size() && shape.compare(shape.size() - hedron.size(), hedron.size(), hedron) == 0)
    return shape.substr(0, shape.size() - 2) + "a";  // polyhedron -> polyhedra
  return shape + "s";
}

std::string run_label(double mu, std::uint64_t seed) {
  char b[64];
  std::snprintf(b, sizeof b, "mu%g-seed%llu", mu, static_cast<unsigned long long>(seed));
  return b;
}

namespace {

dem::IsotropicOptions packing_options(const CalibrateOptions& o, std::uint64_t seed, const std::string& dir) {
  dem::IsotropicOptions p;
  p.n_particles = o.scene.particles;
  p.seed = seed;
  p.pressure = o.scene.pressure;
  p.polydispersity = o.scene.polydispersity;
  p.engine.alpha_t = o.scene.alpha_t;  // recorded in the snapshot; compaction is frictionless
  p.engine.threads = 1;
  p.out_dir = dir;
  if (o.packing_max_steps > 0) p.max_steps = o.packing_max_steps;
  // For every shape: IsotropicOptions::validate checks it for polyhedra, and spheres ignore it.
  p.merge_length = o.scene.merge_length;
  if (is_sphere(o.shape)) {
    p.engine.dt_fraction = stable_dt(p);  // polydisperse packings need a smaller step
  } else {
    // As `simulate isotropic --shape`: the default rounding r_s, a gas whose
    // bounding spheres stay below the sequential-addition limit, and 0.9 of
    // the time-step limit of the shape's contact points with their lever arms
    // (the triaxial run takes the snapshot's step).
    p.shape = o.shape;
    p.phi_gas = 0.2;
    // Approach the pressure from above: compressed from below, frictionless
    // polyhedra creep at 1e-4 and never become static; at ten times the
    // pressure they jam (docs/relaxation.md, "Polyhedra").
    p.preload_pressure = dem::default_preload_pressure(true, o.scene.pressure);
    p.engine.dt_fraction =
        std::min(p.engine.dt_fraction, 0.9 * dem::polyhedron_dt_limit_tau(o.shape, p.rounding, p.engine));
  }
  return p;
}

dem::TriaxialOptions run_options(const CalibrateOptions& o, double mu, const std::string& from,
                                 const std::string& dir) {
  dem::TriaxialOptions t;
  t.from = from;
  t.out_dir = dir;
  t.mu = mu;
  t.alpha_t = o.scene.alpha_t;
  t.pressure = o.scene.pressure;
  t.instances = o.scene.instances;
  t.max_strain = o.scene.max_strain;
  t.inertial_number = o.scene.inertial_number;
  t.relax.max_time = o.scene.relax_max_time;
  t.shape = o.shape;
  if (o.scene.moduli == "probe") {
    t.moduli = dem::ModuliMethod::Probe;
    t.probe.relax_time = o.scene.probe_relax_time;
  }
  t.engine.threads = 1;  // one engine per worker; also what makes resumes exact
  return t;
}

}  // namespace

void CalibrateOptions::validate() const {
  if (shape.empty()) throw ConfigError("--shape is empty");
  if (!is_sphere(shape) && scene.polydispersity != 0)
    throw ConfigError("--polydispersity applies to spheres only (polyhedral scenes are monodisperse)");
  if (frictions.empty()) throw ConfigError("--frictions: give at least one friction coefficient");
  for (std::size_t i = 0; i < frictions.size(); ++i) {
    const double mu = frictions[i];
    if (!(std::isfinite(mu) && mu > 0 && mu <= 10))
      throw ConfigError("--frictions: " + std::to_string(mu) + " is not in (0, 10]");
    for (std::size_t j = 0; j < i; ++j)
      if (run_label(frictions[j], 1) == run_label(mu, 1))
        throw ConfigError("--frictions: " + run_label(mu, 1).substr(2) + " is given twice");
  }
  for (double h : holdout) {
    const bool found = std::any_of(frictions.begin(), frictions.end(),
                                   [&](double mu) { return run_label(mu, 1) == run_label(h, 1); });
    if (!found) throw ConfigError("--holdout " + std::to_string(h) + " is not one of --frictions");
  }
  if (holdout.size() >= frictions.size())
    throw ConfigError("--holdout: every friction is held out, nothing is left to fit");
  if (seeds < 1 || seeds > 1000) throw ConfigError("--seeds must be in [1, 1000]");
  if (!from_packings.empty() && static_cast<int>(from_packings.size()) != seeds)
    throw ConfigError("--from-packings: " + std::to_string(from_packings.size()) + " packing(s) for " +
                      std::to_string(seeds) + " seed(s): give one packing per seed");
  for (const auto& f : from_packings)
    if (f.empty()) throw ConfigError("--from-packings: an empty file name");
  if (first_seed < 1) throw ConfigError("--first-seed must be >= 1");
  if (jobs < 0) throw ConfigError("--jobs must be >= 0 (0: one per hardware thread)");
  if (out_dir.empty()) throw ConfigError("--out: a campaign folder is required");
  if (scene.instances < 3)
    throw ConfigError("--instances must be >= 3 (the fit needs pre-peak rows beyond the isotropic one)");
  if (!(scene.relax_max_time > 0)) throw ConfigError("relaxation time must be positive");
  if (scene.moduli != "linear" && scene.moduli != "probe")
    throw ConfigError("--moduli '" + scene.moduli + "': expected linear or probe");
  // The engine's own checks, before anything runs.
  packing_options(*this, first_seed, "").validate();
  run_options(*this, frictions.front(), "x", "").validate();
  fit.validate();
}

namespace {

nlohmann::json scene_json(const CalibrateOptions& o, const std::vector<std::string>& sources) {
  const CampaignScene& s = o.scene;
  nlohmann::json j = {{"shape", o.shape},
          {"particles", s.particles},
          {"p_over_estar", s.pressure},
          {"inertial_number_bound", s.inertial_number},
          {"alpha_t", s.alpha_t},
          {"instances", s.instances},
          {"max_strain", s.max_strain},
          {"polydispersity", s.polydispersity},
          {"relax_max_time_tau", s.relax_max_time},
          {"moduli", s.moduli},
          {"probe_relax_time_tau", s.moduli == "probe" ? s.probe_relax_time : 0.0}};
  // Polyhedra only, and only when set: the campaigns made before the option,
  // and sphere campaigns, resume as they were (check_existing names the option
  // when a campaign made before merging was the default is resumed without it).
  if (!is_sphere(o.shape) && s.merge_length != 0) j["merge_length"] = s.merge_length;
  // Packings given (--from-packings): their runs are valid for those files only.
  if (!sources.empty()) j["from_packings"] = sources;
  return j;
}

// A folder used before must hold a campaign of the same scene: its packings
// and runs are only valid for that scene.
nlohmann::json check_existing(const std::string& path, const nlohmann::json& scene) {
  if (!fs::exists(path)) return nlohmann::json::object();
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, 0, std::string("not a campaign file: ") + e.what());
  }
  if (!j.is_object() || j.value("schema", "") != kCampaignSchema || !j.contains("scene"))
    throw InputError(path, 0, std::string("not a campaign file (schema ") + kCampaignSchema + ")");
  const nlohmann::json& old = j["scene"];
  for (auto it = scene.begin(); it != scene.end(); ++it) {
    if (!old.contains(it.key()) || old[it.key()] != it.value()) {
      // Polyhedral campaigns made before merging became the default (2026-12-24) hold no merge_length.
      const std::string hint = it.key() == "merge_length" && !old.contains(it.key())
                                   ? " (one spring per point, the default before 2026-12-24: --merge-length 0)"
                                   : "";
      throw ConfigError(path + ": this folder holds a campaign with " + it.key() + " = " +
                        (old.contains(it.key()) ? old[it.key()].dump() : "(none)") + hint + ", the options give " +
                        it.value().dump() + "; rerun with the same options to resume it, or use another --out");
    }
  }
  for (auto it = old.begin(); it != old.end(); ++it)
    if (!scene.contains(it.key()))
      throw ConfigError(path + ": this folder holds a campaign with " + it.key() + " = " + it.value().dump() +
                        ", the options give none; rerun with the same options to resume it, or use another --out");
  return j;
}

// Status, progress and ETA of the runs, shared by the workers.
class Monitor {
 public:
  // runs_all: ids 0 .. runs_all - 1; runs_total: of them, the runs of this
  // rank (the others keep fraction 0 and do not count).
  Monitor(const std::function<void(const CampaignProgress&)>& fn, int runs_all, int runs_total)
      : fn_(fn), t0_(Clock::now()), total_(runs_total), fraction_(runs_all, 0.0), start_(runs_all, -1.0) {}

  void event(CampaignProgress::Event e, const std::string& msg) {
    std::lock_guard<std::mutex> lock(mu_);
    emit(e, msg);
  }
  // Packing k's state row (throttled like the strain of a run); end_packing
  // removes it from the status line.
  void packing_state(std::size_t k, std::uint64_t seed, const dem::StateRow& r) {
    std::lock_guard<std::mutex> lock(mu_);
    packings_[k] = {seed, r.phase, r.steps, r.phi, r.p_over_estar, r.z, r.ke_ratio};
    if (seconds_since(t0_) - last_status_ > 2.0) emit(CampaignProgress::Event::kStatus, "");
  }
  void end_packing(std::size_t k) {
    std::lock_guard<std::mutex> lock(mu_);
    packings_.erase(k);
  }
  void start_run(int i, const std::string& label, double max_strain, int instances) {
    std::lock_guard<std::mutex> lock(mu_);
    active_[i] = {label, 0.0, max_strain, 0, instances};
  }
  // Loading progress of run i: eps_q and the next instance.
  void strain(int i, double eps_q, int next) {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = active_.find(i);
    if (it == active_.end()) return;
    it->second.eps_q = eps_q;
    it->second.next_instance = next;
    set_fraction(i, work_fraction(it->second));
    if (seconds_since(t0_) - last_status_ > 2.0) emit(CampaignProgress::Event::kStatus, "");
  }
  void row(int i, const std::string& msg, double eps_q, int next) {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = active_.find(i);
    if (it != active_.end()) {
      it->second.eps_q = eps_q;
      it->second.next_instance = next;
      set_fraction(i, work_fraction(it->second));
    }
    emit(CampaignProgress::Event::kRow, msg);
  }
  void end_run(int i, bool done, const std::string& msg) {
    std::lock_guard<std::mutex> lock(mu_);
    active_.erase(i);
    if (done) {
      ++done_;
      set_fraction(i, 1.0);
    }
    emit(CampaignProgress::Event::kRunDone, msg);
  }
  double elapsed() const { return seconds_since(t0_); }

 private:
  // Work done by a run: half the loading (strain, at a constant rate), half
  // the instances (relaxation and moduli, about the same cost each; they
  // crowd the small strains, where little strain is loaded).
  static double work_fraction(const CampaignProgress::Active& a) {
    return std::clamp(0.5 * a.eps_q / a.max_strain + 0.5 * a.next_instance / a.instances, 0.0, 1.0);
  }
  void set_fraction(int i, double f) {
    const double t = seconds_since(t0_);
    if (start_[i] < 0) {
      // First report of a run: what it had done before this call does not
      // count towards this call's rate.
      start_[i] = t;
      base_ += f;
      if (t_first_ < 0) t_first_ = t;
    }
    fraction_[i] = f;
  }
  void emit(CampaignProgress::Event e, const std::string& msg) {
    if (e == CampaignProgress::Event::kStatus) last_status_ = seconds_since(t0_);
    if (!fn_) return;
    CampaignProgress p;
    p.event = e;
    p.message = msg;
    p.runs_done = done_;
    p.runs_total = total_;
    for (const auto& [k, a] : active_) p.active.push_back(a);
    for (const auto& [k, a] : packings_) p.packings.push_back(a);
    p.elapsed_seconds = seconds_since(t0_);
    double sum = 0;
    for (double f : fraction_) sum += f;
    const double gained = sum - base_;
    // Work = strain (constant loading rate; relaxations are spread over the
    // instances): remaining work at the rate of this call so far.
    // (from the first run's start: the packings before it are no run work)
    if (gained > 1e-3 * total_ && t_first_ >= 0)
      p.eta_seconds = (p.elapsed_seconds - t_first_) * (total_ - sum) / gained;
    fn_(p);
  }

  std::function<void(const CampaignProgress&)> fn_;
  Clock::time_point t0_;
  int total_ = 0, done_ = 0;
  std::vector<double> fraction_, start_;
  double base_ = 0, last_status_ = -1e9, t_first_ = -1;
  std::map<int, CampaignProgress::Active> active_;
  std::map<std::size_t, CampaignProgress::Packing> packings_;
  std::mutex mu_;
};

// Tasks with at most one dependency, run by `jobs` worker threads.
class Scheduler {
 public:
  int add(std::function<void()> fn, int dep = -1) {
    tasks_.push_back({std::move(fn), dep});
    return static_cast<int>(tasks_.size()) - 1;
  }
  // Runs everything; tasks whose dependency threw are skipped. Returns the
  // first exception (nullptr if none).
  std::exception_ptr run(int jobs, const std::function<bool()>& stop) {
    std::vector<std::thread> pool;
    for (int w = 0; w < jobs; ++w) pool.emplace_back([&] { work(stop); });
    for (auto& t : pool) t.join();
    return error_;
  }

 private:
  struct Task {
    std::function<void()> fn;
    int dep = -1;
    int state = 0;  // 0 waiting, 1 running, 2 done, 3 failed or skipped
  };
  void work(const std::function<bool()>& stop) {
    std::unique_lock<std::mutex> lock(mu_);
    for (;;) {
      int pick = -1;
      bool pending = false;
      for (std::size_t k = 0; k < tasks_.size(); ++k) {
        Task& t = tasks_[k];
        if (t.state != 0) continue;
        if (t.dep >= 0 && tasks_[t.dep].state == 3) {
          t.state = 3;
          cv_.notify_all();
          continue;
        }
        pending = true;
        if ((t.dep < 0 || tasks_[t.dep].state == 2) && pick < 0) pick = static_cast<int>(k);
      }
      if (pick < 0) {
        if (!pending) return;
        cv_.wait(lock);
        continue;
      }
      if (stop()) {
        tasks_[pick].state = 3;
        cv_.notify_all();
        continue;
      }
      tasks_[pick].state = 1;
      lock.unlock();
      bool ok = true;
      try {
        tasks_[pick].fn();
      } catch (...) {
        ok = false;
        std::lock_guard<std::mutex> g(err_mu_);
        if (!error_) error_ = std::current_exception();
      }
      lock.lock();
      tasks_[pick].state = ok ? 2 : 3;
      cv_.notify_all();
    }
  }

  std::vector<Task> tasks_;
  std::mutex mu_, err_mu_;
  std::condition_variable cv_;
  std::exception_ptr error_;
};

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot read file");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The metadata value of key k in snapshot s ("" if absent).
std::string meta(const dem::Snapshot& s, const char* k) {
  auto it = s.metadata.find(k);
  return it == s.metadata.end() ? std::string() : it->second;
}

// The snapshot is an isotropic packing of this scene's size and this seed.
bool packing_of(const dem::Snapshot& s, const CalibrateOptions& o, std::uint64_t seed) {
  return meta(s, "protocol") == "isotropic" && meta(s, "seed") == std::to_string(seed) &&
         s.scene.particles.size() == o.scene.particles;
}

// A packing made before is reused when it is a converged isotropic snapshot
// of this scene and seed.
bool packing_done(const std::string& path, const CalibrateOptions& o, std::uint64_t seed) {
  if (!fs::exists(path)) return false;
  const dem::Snapshot s = dem::read_snapshot(path);
  return packing_of(s, o, seed) && meta(s, "status") == dem::to_string(dem::RunStatus::Converged);
}

// A packing compacted before that did not become static within `max_steps`
// (no checkpoint left, status not converged, as many steps as allowed): its
// failure is final for that limit, and is reported again without a new
// compaction. Returns the snapshot's summary of it, or "" if none.
std::string packing_failed_before(const std::string& path, const CalibrateOptions& o, std::uint64_t seed,
                                  std::int64_t max_steps) {
  if (!fs::exists(path) || fs::exists(fs::path(path).parent_path() / "checkpoint.txt")) return "";
  const dem::Snapshot s = dem::read_snapshot(path);
  if (!packing_of(s, o, seed) || meta(s, "status") == dem::to_string(dem::RunStatus::Converged) ||
      s.scene.steps < max_steps)
    return "";
  return meta(s, "status") + " after " + std::to_string(s.scene.steps) + " steps";
}

// A packing imported before (--from-packings) is reused when it came from the
// same file.
bool imported_done(const std::string& path, const std::string& source) {
  if (!fs::exists(path)) return false;
  const dem::Snapshot s = dem::read_snapshot(path);
  auto it = s.metadata.find("campaign_source");
  return it != s.metadata.end() && it->second == source;
}

bool is_cancel(const std::exception_ptr& e) {
  try {
    std::rethrow_exception(e);
  } catch (const Cancelled&) {
    return true;
  } catch (...) {
    return false;
  }
}

std::string what_of(const std::exception_ptr& e) {
  try {
    std::rethrow_exception(e);
  } catch (const Cancelled&) {
    return "interrupted";
  } catch (const std::exception& x) {
    return x.what();
  } catch (...) {
    return "unknown error";
  }
}


}  // namespace

CalibrateSummary calibrate(const CalibrateOptions& options,
                           const std::function<void(const CampaignProgress&)>& progress) {
  options.validate();
  CalibrateOptions opt = options;
  const auto t0 = Clock::now();
  CalibrateSummary sum;
  farm::SerialGroup serial_group;
  farm::Group& group = opt.group ? *opt.group : serial_group;
  const int rank = group.rank(), ranks = group.size();
  sum.rank = rank;
  sum.ranks = ranks;
  const std::string dir = opt.out_dir;
  fs::create_directories(dir + "/work");
  // One campaign per folder at a time: rank 0 holds the folder's lock for the
  // whole call and every rank stops if it cannot (two calls on one folder
  // interleave rows and checkpoints; folder_lock.hpp).
  std::optional<FolderLock> lock;
  std::exception_ptr lock_error;
  if (rank == 0) {
    try {
      lock.emplace(folder_lock_path(dir), "calibrate");
    } catch (const Error&) {
      lock_error = std::current_exception();
    }
  }
  if (group.barrier_any(lock_error != nullptr)) {
    if (lock_error) std::rethrow_exception(lock_error);
    throw FolderBusyError(dir + ": rank 0 could not lock the campaign folder (it says why)");
  }
  // Packings given: every rank reads them (read only) for their size, which
  // becomes the scene's N; the rank that owns a seed imports its file.
  std::vector<std::string> sources;
  for (const auto& f : opt.from_packings) {
    if (!fs::exists(f)) throw InputError(f, 0, "--from-packings: no such file");
    sources.push_back(fs::absolute(f).lexically_normal().string());
    const int n = interop::read_any_packing(f).scene.particles.size();
    if (sources.size() == 1) opt.scene.particles = n;
    else if (n != opt.scene.particles)
      throw InputError(f, 0, "--from-packings: " + std::to_string(n) + " particles, the first packing has " +
                                 std::to_string(opt.scene.particles) + " (one scene per campaign)");
  }
  // Rank 0 writes the campaign's manifest; every other rank its own record
  // of its runs, which rank 0 merges in (no file is written by two ranks).
  const std::string manifest_path =
      rank == 0 ? dir + "/campaign.json" : dir + "/work/campaign-rank" + std::to_string(rank) + ".json";
  const nlohmann::json scene = scene_json(opt, sources);
  sum.scene = opt.scene;
  const nlohmann::json previous = check_existing(dir + "/campaign.json", scene);
  const auto previous_of = [&](const char* key) {
    if (previous.contains("timing") && previous["timing"].contains(key) && previous["timing"][key].is_number())
      return previous["timing"][key].get<double>();
    return 0.0;
  };
  const double previous_seconds = rank == 0 ? previous_of("cumulative_seconds") : 0.0;
  const double previous_cpu = rank == 0 ? previous_of("cumulative_cpu_seconds") : 0.0;
  // Process CPU time (all threads): on a shared machine the wall time says
  // more about the load than about the campaign.
  const std::clock_t cpu0 = std::clock();
  const auto cpu_seconds = [&] { return static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC; };
  // (A call killed by SIGKILL leaves "running" with the earlier total.)

  std::atomic<bool> stop{false};
  const auto cancelled = [&] { return stop.load() || (opt.cancel && opt.cancel->load()); };

  // Runs: friction-major, then seed (the order of the fit's inputs).
  std::vector<std::uint64_t> seeds;
  for (int k = 0; k < opt.seeds; ++k) seeds.push_back(opt.first_seed + static_cast<std::uint64_t>(k));
  std::vector<double> mus = opt.frictions;
  std::sort(mus.begin(), mus.end());
  for (double mu : mus)
    for (std::uint64_t seed : seeds) {
      RunRecord r;
      r.mu = mu;
      r.seed = seed;
      r.label = run_label(mu, seed);
      r.held_out = std::any_of(opt.holdout.begin(), opt.holdout.end(),
                               [&](double h) { return run_label(h, 1) == run_label(mu, 1); });
      r.trajectory = dir + "/trajectory-" + r.label + ".csv";
      sum.runs.push_back(r);
    }
  for (std::uint64_t seed : seeds)
    sum.packings.push_back(dir + "/work/packing-seed" + std::to_string(seed) + "/snapshot.txt");

  const int jobs = opt.jobs > 0   ? opt.jobs
                   : ranks > 1    ? 1  // one engine per rank: ranks are placed one per core
                                  : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  sum.jobs = jobs;
  std::string rank_error;  // this rank's error, recorded for rank 0
  auto write_manifest = [&](const std::string& status) {
    if (rank > 0 && status == "running") return;  // a rank's record is written once, at its end
    nlohmann::json j;
    j["schema"] = kCampaignSchema;
    j["status"] = status;
    j["preset"] = opt.preset;
    j["scene"] = scene;
    j["frictions"] = mus;
    j["holdout"] = opt.holdout;
    j["seeds"] = seeds;
    j["command"] = opt.command_line;
    j["ranks"] = ranks;
    if (rank > 0) {
      j["rank"] = rank;
      j["error"] = rank_error;
    }
    nlohmann::json runs = nlohmann::json::array();
    for (const auto& r : sum.runs)
      runs.push_back({{"label", r.label},
                      {"mu", r.mu},
                      {"seed", r.seed},
                      {"held_out", r.held_out},
                      {"trajectory", fs::path(r.trajectory).filename().string()},
                      {"status", r.status},
                      {"message", r.message},
                      {"rows", r.rows},
                      {"resumed_from", r.resumed_from},
                      {"wall_seconds", r.wall_seconds}});
    j["runs"] = runs;
    j["timing"] = {{"note", "wall seconds of the last call (a resumed call counts only its own work)"},
                   {"packings", sum.packing_seconds},
                   {"simulation", sum.simulation_seconds},
                   {"fit", sum.fit_seconds},
                   {"total", seconds_since(t0)},
                   {"cumulative_seconds", (status == "running" ? 0.0 : seconds_since(t0)) + previous_seconds},
                   {"cpu_seconds", cpu_seconds()},
                   {"cumulative_cpu_seconds", (status == "running" ? 0.0 : cpu_seconds()) + previous_cpu},
                   {"jobs", jobs}};
    sum.cumulative_seconds = previous_seconds + seconds_since(t0);
    write_file_atomic(manifest_path, j.dump(2) + "\n");
  };
  write_manifest("running");

  // Farming (farm.hpp): run i belongs to rank i mod R, the packing of seed k
  // to rank k mod R, the rank of that seed's first run (runs are
  // friction-major). One rank: packings and runs in one schedule, a run
  // starting as soon as its packing is there. R ranks: the packings first,
  // then (after a barrier that is also the vote "did a packing fail or stop")
  // the runs; a rank needing a packing made elsewhere would otherwise have to
  // wait for it, or make it again.
  const int n_runs = static_cast<int>(sum.runs.size());
  std::vector<bool> owns_run(sum.runs.size(), false);
  for (int i : farm::runs_of_rank(n_runs, rank, ranks)) owns_run[i] = true;
  const auto owns_packing = [&](std::size_t k) { return static_cast<int>(k % ranks) == rank; };
  Monitor mon(progress, n_runs, static_cast<int>(std::count(owns_run.begin(), owns_run.end(), true)));
  Scheduler sched, sched_runs;
  std::vector<int> packing_task(seeds.size(), -1);
  std::vector<double> packing_seconds(seeds.size(), 0.0);
  // Why a packing's runs cannot start ("" = they can): set by its task,
  // read by its runs, which the scheduler starts only after it.
  std::vector<std::string> packing_failed(seeds.size());
  const auto t_sim = Clock::now();
  for (std::size_t k = 0; k < seeds.size(); ++k) {
    if (!owns_packing(k)) continue;
    packing_task[k] = sched.add([&, k] {
      const std::string snap = sum.packings[k];
      if (!sources.empty()) {
        // Given packing: imported as the seed's snapshot (the runs start from it).
        if (imported_done(snap, sources[k])) {
          mon.event(CampaignProgress::Event::kPacking,
                    "packing seed " + std::to_string(seeds[k]) + ": reused " + snap + " (from " + sources[k] + ")");
          return;
        }
        dem::Snapshot in = interop::read_any_packing(sources[k]);
        in.metadata["campaign_source"] = sources[k];
        fs::create_directories(fs::path(snap).parent_path());
        dem::write_snapshot(snap, in);
        mon.event(CampaignProgress::Event::kPacking, "packing seed " + std::to_string(seeds[k]) + ": " +
                                                         sources[k] + " (" + std::to_string(in.scene.particles.size()) +
                                                         " spheres, no compaction)");
        return;
      }
      if (packing_done(snap, opt, seeds[k])) {
        mon.event(CampaignProgress::Event::kPacking,
                  "packing seed " + std::to_string(seeds[k]) + ": reused " + snap);
        return;
      }
      // Every run of this packing finished before (a complete trajectory,
      // the test its run makes below): the packing is not needed, e.g. in a
      // campaign folder shipped or copied without its work/ folder, which a
      // call with other fit options (--friction-slope, ...) only refits.
      {
        int runs_of_seed = 0, finished = 0;
        for (const RunRecord& r : sum.runs) {
          if (r.seed != seeds[k]) continue;
          ++runs_of_seed;
          if (fs::exists(r.trajectory) &&
              static_cast<int>(read_trajectory(r.trajectory).rows.size()) == opt.scene.instances)
            ++finished;
        }
        if (runs_of_seed > 0 && finished == runs_of_seed) {
          mon.event(CampaignProgress::Event::kPacking,
                    "packing seed " + std::to_string(seeds[k]) + ": not needed, its " + std::to_string(runs_of_seed) +
                        " runs finished before");
          return;
        }
      }
      const std::int64_t max_steps = packing_options(opt, seeds[k], "").max_steps;
      if (ranks == 1) {
        const std::string before = packing_failed_before(snap, opt, seeds[k], max_steps);
        if (!before.empty()) {
          packing_failed[k] = "packing seed " + std::to_string(seeds[k]) + " (" + snap + ") not static: " + before +
                              " (an earlier call; a larger --packing-max-steps tries again)";
          mon.event(CampaignProgress::Event::kPacking, packing_failed[k] + "; its runs fail");
          return;
        }
      }
      const auto tk = Clock::now();
      mon.event(CampaignProgress::Event::kPacking,
                "packing seed " + std::to_string(seeds[k]) + ": isotropic compaction of " +
                    std::to_string(opt.scene.particles) + " " + shape_plural(opt.shape) + " to p/E* = " +
                    std::to_string(opt.scene.pressure));
      dem::IsotropicOptions po = packing_options(opt, seeds[k], fs::path(snap).parent_path().string());
      fs::create_directories(po.out_dir);
      // A polyhedral packing can take longer than all its runs: it is
      // checkpointed exactly (run_isotropic) and an interrupted one goes on
      // from its last checkpoint, to the packing an uninterrupted call makes.
      po.checkpoint_interval = kPackingCheckpointTau;
      po.checkpoint_path = po.out_dir + "/checkpoint.txt";
      po.stop = [&] { return cancelled(); };
      if (fs::exists(po.checkpoint_path)) {
        po.resume = dem::read_snapshot(po.checkpoint_path);
        mon.event(CampaignProgress::Event::kPacking,
                  "packing seed " + std::to_string(seeds[k]) + ": resumed from its checkpoint at step " +
                      std::to_string(po.resume->scene.steps));
      }
      dem::IsotropicSummary s;
      try {
        s = dem::run_isotropic(po, [&](const dem::StateRow& row) { mon.packing_state(k, seeds[k], row); });
      } catch (...) {
        mon.end_packing(k);
        throw;
      }
      mon.end_packing(k);
      packing_seconds[k] = seconds_since(tk);
      if (s.status != dem::RunStatus::Converged && cancelled()) throw Cancelled{};
      // Ended: the snapshot is the packing, nothing is left to resume.
      fs::remove(po.checkpoint_path);
      fs::remove(po.checkpoint_path + ".csv");
      if (s.status != dem::RunStatus::Converged) {
        const std::string what = "packing seed " + std::to_string(seeds[k]) + " (" + snap + ") " +
                                 dem::to_string(s.status) + ": " + s.message +
                                 " (a triaxial run needs a static isotropic packing)";
        // Under several ranks the others start the runs from the files: stop all.
        if (ranks > 1 || s.status == dem::RunStatus::Failed) throw NumericalError(what);
        // Not static within the step limit: its runs fail, the others go on
        // (skip_failed_runs fits without them); the snapshot records it.
        packing_failed[k] = what;
        mon.event(CampaignProgress::Event::kPacking, what + "; its runs fail");
        return;
      }
      char line[300];
      std::snprintf(line, sizeof line,
                    "packing seed %llu: %s, phi %.4f, Z_c %.3f, %d rattlers, %.1f s",
                    static_cast<unsigned long long>(seeds[k]), dem::to_string(s.status), s.phi,
                    s.micro.zc_nonrattler, s.micro.n_rattlers, packing_seconds[k]);
      mon.event(CampaignProgress::Event::kPacking, line);
    });
  }
  for (std::size_t i = 0; i < sum.runs.size(); ++i) {
    if (!owns_run[i]) continue;
    const std::size_t k = static_cast<std::size_t>(
        std::find(seeds.begin(), seeds.end(), sum.runs[i].seed) - seeds.begin());
    (ranks == 1 ? sched : sched_runs).add(
        [&, i, k] {
          RunRecord& r = sum.runs[i];
          if (fs::exists(r.trajectory)) {
            const Trajectory t = read_trajectory(r.trajectory);
            if (static_cast<int>(t.rows.size()) == opt.scene.instances) {
              r.rows = r.resumed_from = opt.scene.instances;
              r.status = "reused";
              mon.end_run(static_cast<int>(i), true, r.label + ": finished before, reused");
              return;
            }
          }
          if (!packing_failed[k].empty()) {
            r.status = "failed";
            r.message = packing_failed[k];
            mon.end_run(static_cast<int>(i), false, r.label + ": failed: " + r.message);
            return;
          }
          const auto tr = Clock::now();
          const std::string work = dir + "/work/" + r.label;
          fs::create_directories(work);
          dem::TriaxialOptions to = run_options(opt, r.mu, sum.packings[k], work);
          to.progress_interval = 0.5;
          const int id = static_cast<int>(i);
          mon.start_run(id, r.label, opt.scene.max_strain, opt.scene.instances);
          to.loading_status = [&, id](double eps_q, int next) {
            mon.strain(id, eps_q, next);
          };
          // The run stops itself, in the loading or in an instance's relaxation,
          // leaving what a kill would; the call below turns that into Cancelled.
          to.stop = cancelled;
          to.progress = [&, id](const TrajectoryRow* row, const std::string& line) {
            // The row is on disk when this is called.
            if (row) {
              ++r.rows;
              mon.row(id, r.label + "  " + line, row->eps_q, r.rows);
            }
          };
          // Rows already present (a resumed run): counted before it continues.
          const std::string wt = work + "/trajectory.csv";
          r.rows = r.resumed_from = fs::exists(wt) ? static_cast<int>(read_trajectory(wt).rows.size()) : 0;
          dem::TriaxialSummary ts;
          try {
            ts = dem::run_triaxial(to);
            if (ts.status != dem::RunStatus::Converged && cancelled()) throw Cancelled{};
          } catch (const Cancelled&) {
            r.status = "interrupted";
            r.wall_seconds = seconds_since(tr);
            mon.end_run(id, false, r.label + ": interrupted at " + std::to_string(r.rows) + " rows");
            return;
          } catch (const std::exception& e) {
            r.status = "failed";
            r.message = e.what();
            r.wall_seconds = seconds_since(tr);
            mon.end_run(id, false, r.label + ": failed: " + r.message);
            stop = true;  // a set-up error repeats in every run: stop the campaign
            throw;
          }
          r.wall_seconds = seconds_since(tr);
          r.rows = ts.instances_done;
          if (ts.status == dem::RunStatus::Converged) {
            // The campaign's copy appears only complete, atomically.
            write_file_atomic(r.trajectory, slurp(wt));
            r.status = "done";
            char line[200];
            std::snprintf(line, sizeof line, "%s: done, %d rows, %.0f s", r.label.c_str(), r.rows,
                          r.wall_seconds);
            mon.end_run(id, true, line);
          } else {
            r.status = "failed";
            r.message = ts.message;
            mon.end_run(id, false, r.label + ": " + dem::to_string(ts.status) + ": " + ts.message);
          }
        },
        ranks == 1 ? packing_task[k] : -1);
  }
  std::exception_ptr err = sched.run(jobs, cancelled);
  bool others_stopped = false;  // a rank ended early (failed or interrupted): nobody fits
  if (ranks > 1) {
    // Collective 1: the packings are on disk everywhere, or some rank failed
    // or was stopped making one (then nobody starts the runs).
    if (group.barrier_any(err != nullptr || cancelled())) others_stopped = true;
    else err = sched_runs.run(jobs, cancelled);
  }
  for (std::size_t k = 0; k < seeds.size(); ++k) sum.packing_seconds += packing_seconds[k];
  sum.simulation_seconds = seconds_since(t_sim);
  if (ranks > 1) {
    // Collective 2: every rank's runs are complete (and their files written),
    // or not. Ranks > 0 record their runs for rank 0 first.
    const bool mine_complete =
        !err && !others_stopped && !cancelled() && [&] {
          for (std::size_t i = 0; i < sum.runs.size(); ++i)
            if (owns_run[i] && sum.runs[i].status != "done" && sum.runs[i].status != "reused") return false;
          return true;
        }();
    // A packing stopped by a signal is an interruption, not an error.
    const bool failed_here = err && !is_cancel(err);
    if (rank > 0) {
      if (failed_here) rank_error = what_of(err);
      write_manifest(mine_complete ? "completed" : failed_here ? "error" : "interrupted");
    }
    const bool all_complete = !group.barrier_any(!mine_complete);
    if (rank > 0) {
      if (failed_here) std::rethrow_exception(err);  // after the collectives: the others are not left waiting
      sum.status = all_complete ? CampaignStatus::kCompleted
                   : mine_complete ? CampaignStatus::kInterrupted
                                   : (std::any_of(sum.runs.begin(), sum.runs.end(),
                                                  [](const RunRecord& r) { return r.status == "failed"; })
                                          ? CampaignStatus::kRunFailed
                                          : CampaignStatus::kInterrupted);
      sum.message = all_complete ? "this rank's runs are complete; rank 0 fits"
                                 : "a rank's runs are not complete (rank 0's campaign.json says which); "
                                   "run the same command again to resume";
      sum.wall_seconds = seconds_since(t0);
      return sum;
    }
    // Rank 0: the other ranks' runs, as they recorded them.
    for (int r = 1; r < ranks; ++r) {
      const std::string path = dir + "/work/campaign-rank" + std::to_string(r) + ".json";
      const nlohmann::json j = campaign_detail::read_json_file(path, "written by another rank of this campaign");
      if (j.value("error", std::string()) != "" && rank_error.empty())
        rank_error = "rank " + std::to_string(r) + ": " + j["error"].get<std::string>();
      if (j.contains("timing") && j["timing"].contains("packings"))
        sum.packing_seconds += j["timing"]["packings"].get<double>();
      const auto& runs = j.at("runs");
      for (std::size_t i = 0; i < sum.runs.size(); ++i) {
        if (static_cast<int>(i % ranks) != r) continue;
        RunRecord& rec = sum.runs[i];
        for (const auto& x : runs)
          if (x.value("label", std::string()) == rec.label) {
            rec.status = x.value("status", rec.status);
            rec.message = x.value("message", rec.message);
            rec.rows = x.value("rows", rec.rows);
            rec.resumed_from = x.value("resumed_from", rec.resumed_from);
            rec.wall_seconds = x.value("wall_seconds", rec.wall_seconds);
          }
      }
    }
    if (!failed_here && !rank_error.empty()) {
      sum.status = CampaignStatus::kRunFailed;
      sum.message = rank_error;
      sum.wall_seconds = seconds_since(t0);
      write_manifest("error");
      return sum;
    }
  }

  if (err) {
    try {
      std::rethrow_exception(err);
    } catch (const Cancelled&) {
      // a packing interrupted: handled below as an interruption
    } catch (...) {
      write_manifest("error");
      throw;
    }
  }
  const bool all_done = std::all_of(sum.runs.begin(), sum.runs.end(), [](const RunRecord& r) {
    return r.status == "done" || r.status == "reused";
  });
  const bool any_failed =
      std::any_of(sum.runs.begin(), sum.runs.end(), [](const RunRecord& r) { return r.status == "failed"; });
  const bool only_failed_left = std::all_of(sum.runs.begin(), sum.runs.end(), [](const RunRecord& r) {
    return r.status == "done" || r.status == "reused" || r.status == "failed";
  });
  const bool skipping = opt.skip_failed_runs && any_failed && only_failed_left;
  if (!all_done && !skipping) {
    sum.status = any_failed ? CampaignStatus::kRunFailed : CampaignStatus::kInterrupted;
    int rows = 0, total = 0;
    for (const auto& r : sum.runs) {
      rows += r.rows;
      total += opt.scene.instances;
    }
    sum.message = any_failed ? "a run failed (see its message); the others are complete or resumable. The runs "
                               "are deterministic: the same command fails the same way; with --skip-failed it "
                               "fits without the failed runs once the others are done"
                             : "interrupted with " + std::to_string(rows) + " of " + std::to_string(total) +
                                   " instances measured; run the same command again to resume";
    sum.wall_seconds = seconds_since(t0);
    write_manifest(to_string(sum.status));
    return sum;
  }

  // The fit: training runs in the fixed (friction, seed) order.
  const auto tf = Clock::now();
  mon.event(CampaignProgress::Event::kFit, "fit: Eq. 29 to the training runs");
  std::vector<Trajectory> train, held;
  std::vector<const RunRecord*> skipped;
  for (const auto& r : sum.runs) {
    if (r.status == "failed") {
      skipped.push_back(&r);
      continue;
    }
    (r.held_out ? held : train).push_back(read_trajectory(r.trajectory));
  }
  if (train.empty()) {
    write_manifest("error");
    throw InputError(dir, 0, "every training run failed: nothing to fit");
  }
  FitOptions fo = opt.fit;
  if (fo.command_line.empty()) fo.command_line = opt.command_line;
  // A failed fit still records the campaign's time (the next call adds to it).
  const auto fit_failed = [&] {
    sum.fit_seconds = seconds_since(tf);
    write_manifest("error");
  };
  Calibration cal = [&] {
    try {
      return fit_calibration(train, fo, &sum.fit);
    } catch (...) {
      fit_failed();
      throw;
    }
  }();
  if (sum.fit.status != FitStatus::Converged) {
    fit_failed();
    throw NumericalError("fit: " + sum.fit.message + "; no calibration written (the trajectories are kept)");
  }
  {
    nlohmann::json prov = nlohmann::json::parse(cal.provenance_json);
    prov["generator"] = "polyelastic calibrate";
    nlohmann::json c = {{"preset", opt.preset}, {"scene", scene}, {"frictions_fitted", nlohmann::json::array()},
                        {"frictions_held_out", nlohmann::json::array()}, {"seeds", seeds}};
    for (const auto& r : sum.runs)
      if (r.seed == seeds.front()) c[r.held_out ? "frictions_held_out" : "frictions_fitted"].push_back(r.mu);
    if (!skipped.empty()) {
      nlohmann::json f = nlohmann::json::array();
      for (const RunRecord* r : skipped) f.push_back({{"label", r->label}, {"message", r->message}});
      c["runs_failed"] = f;
    }
    prov["campaign"] = c;
    cal.provenance_json = prov.dump();
  }
  sum.calibration_path = dir + "/calibration.json";
  write_calibration(sum.calibration_path, cal);
  if (fo.method == FitMethod::Joint) {
    FitOptions two = fo;
    two.method = FitMethod::TwoStage;
    two.s_K_zero = true;  // by construction of the two-stage fit
    two.constraints = false;
    two.weights = FitWeights::Independent;  // the joint fit's options that it does not take
    two.friction_slope = false;             // the paper's Eq. 29
    try {
      Calibration c2 = fit_calibration(train, two, &sum.paper_procedure_fit);
      if (sum.paper_procedure_fit.status == FitStatus::Converged)
        sum.paper_procedure = std::move(c2);
      else
        sum.paper_procedure_note = sum.paper_procedure_fit.message;
    } catch (const Error& e) {
      // Only this comparison is lost; the calibration is written and valid.
      sum.paper_procedure_note = e.what();
    }
  }
  sum.calibration = cal;
  ValidateOptions vo;
  vo.peak_tolerance = fo.peak_tolerance;  // the fit's own pre-peak rule
  if (!held.empty()) sum.holdout_validation = validate(cal, held, vo);
  // Every run, training and held out: what the left-out checks validate.
  std::vector<Trajectory> runs = train;
  runs.insert(runs.end(), held.begin(), held.end());
  if (sum.fit.n_packings >= 2) {
    try {
      sum.new_packing_validation = validate_new_packings(train, runs, fo, vo);
    } catch (const Error& e) {
      // The calibration is written and valid; only this check could not be made.
      NewPackingValidation nv;
      nv.note = std::string("a refit without one packing failed: ") + e.what();
      sum.new_packing_validation = nv;
    }
  }
  {
    std::set<double> run_frictions;
    for (const auto& t : runs)
      if (const auto mu = t.meta_number("mu")) run_frictions.insert(*mu);
    if (run_frictions.size() >= 3) {
      try {
        sum.friction_validation = validate_left_out(runs, runs, fo, vo, LeftOut::Friction);
      } catch (const Error& e) {
        LeftOutValidation lv;
        lv.left_out = LeftOut::Friction;
        lv.note = std::string("a refit without one friction failed: ") + e.what();
        sum.friction_validation = lv;
      }
    }
  }
  sum.fit_seconds = seconds_since(tf);
  sum.status = CampaignStatus::kCompleted;
  sum.message = "calibration written";
  if (!skipped.empty()) {
    sum.message += " without the failed run(s)";
    for (const RunRecord* r : skipped) sum.message += " " + r->label;
    sum.message += " (--skip-failed)";
  }
  sum.wall_seconds = seconds_since(t0);
  write_manifest("completed");
  return sum;
}

}  // namespace polyelastic
