// The study's experiment (docs/physics.md, Protocol, Measurements): uniaxial
// loading–unloading cycles of a deposited packing, every state relaxed
// (stepwise, the default) or sampled on the fly (continuous), measured, and
// analysed per cycle and per job.
//
// Output contract: the observer gets one StateRecord per state, one
// CycleRecord per cycle and one JobRecord at the end; their JSON forms
// (records_json.h) are what the worker streams, the store keeps and scripts
// read. States are numbered 0, 1, 2, ... across the whole job ("index"); the
// last state of a cycle is the first of the next and is reported once.
// Snapshots (positions, radii, contact forces) follow the deposit, each
// cycle's final loading state and each cycle's last state.
//
// Each state is relaxed to static by relax() (relax.h), or sampled on the
// fly by advance_continuous(); a state that reaches relax_max_steps is
// recorded with converged = false.
//
// Checkpoints hold the system state, the protocol position and everything
// the per-cycle analysis has accumulated, so a resumed run produces the same
// records bit for bit (wall-time fields aside).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "dem/stationarity.h"
#include "dem/bulk_modulus.h"
#include "dem/measure.h"
#include "dem/mohr_fit.h"
#include "dem/relax.h"
#include "dem/snapshot.h"
#include "dem/system.h"

namespace granlab {

enum class Phase { kLoad = 0, kUnload = 1 };
const char* phase_name(Phase p);

struct StateRecord {
  int cycle = 0;
  Phase phase = Phase::kLoad;
  std::int64_t index = 0;        // across the job, from 0
  std::int64_t cycle_index = 0;  // within the cycle's own states
  StateMeasure m;
  std::int64_t steps = 0;        // relaxation steps of this state
  double sim_time = 0;           // s, total simulated time at this state
  double criterion = 0;          // final value of the relaxation criterion
  bool converged = false;
  double dt = 0;
  double wall_s = 0;             // wall time of this state's relaxation
};

struct CycleRecord {
  int cycle = 0;
  bool complete = true;          // false: unloading hit eps_min before sigma_unload
  int load_states = 0, unload_states = 0;
  std::optional<MohrFit> mohr, mohr_c0;
  std::string mohr_error, mohr_c0_error;
  // The same envelope with sigma_xx by Love–Weber instead of the line.
  std::optional<MohrFit> mohr_lw;
  std::string mohr_lw_error;
  std::optional<BulkModulusAnalysis> bulk;
  std::string bulk_error;
  double coordination = 0, porosity = 0, entropy = 0;  // at the final loading state
  std::vector<std::uint64_t> angle_counts;             // at the final loading state
  // The anisotropies at the final loading state (fabric.h).
  double a_c = 0, a_n = 0, a_t = 0, q_over_p_sff = 0;
  // Over the cycle's path, from the state it starts at (the deposit, or the
  // previous cycle's last state) through each of its states in order: the
  // work the pistons did on the sample per unit deposit volume, the sum of
  // trapezoids of sigma_yy d eps_yy (J/m^3; what the loop dissipates, plus
  // the change of stored energy, small at a limit cycle), and the residual
  // strain eps_yy(last) - eps_yy(start), the ratchet. Empty for a cycle
  // resumed from a checkpoint of protocol version 4 or older, which did not
  // keep them.
  std::optional<double> loop_work, strain_ratchet;
  std::int64_t steps = 0;
  double wall_s = 0;
  bool stationary = false;       // the last stationary_window cycles met the rule (dem/stationarity.h)
  CycleDrift drift;              // relative change per cycle over the last cycles
};

struct JobRecord {
  int cycles = 0;
  std::optional<int> limit_cycle;
  std::optional<double> phi_min_deg;   // theory's phi_min matching the simulated mu_M
  std::string phi_min_reason;          // when there is none
  std::optional<double> theory_mu_m;   // theory at the scene's theory_phi_min_deg
  std::int64_t steps = 0;
  std::int64_t states = 0;
  double wall_s = 0;
};

class ProtocolObserver {
 public:
  virtual ~ProtocolObserver() = default;
  virtual void on_state(const StateRecord&) {}
  virtual void on_cycle(const CycleRecord&) {}
  virtual void on_job(const JobRecord&) {}
  // Right after the state it pictures (snapshot.h says which states).
  virtual void on_snapshot(const SnapshotRecord&) {}
  // Called after each state; returning true stops the run at this state
  // boundary (a checkpoint taken then resumes exactly there).
  virtual bool should_stop() { return false; }
};

class Protocol {
 public:
  // Deposits and prepares the initial packing.
  static Result<Protocol> create(const Scene& scene);
  // A checkpoint of the same scene.
  static Result<Protocol> resume(const Scene& scene, std::string_view checkpoint);
  // Whether `checkpoint` could be resumed for the scene of this hash, by its
  // envelope only (checksum, magic, versions, scene hash) without building a
  // packing: cheap enough for the server to check every upload.
  static Status check_checkpoint(std::string_view checkpoint, std::string_view scene_hash);

  // Runs until the job ends or the observer asks to stop.
  Status run(ProtocolObserver& obs);
  bool finished() const { return finished_; }
  std::string checkpoint() const;

  const System& system() const { return sys_; }
  int cycle() const { return cycle_; }
  std::int64_t next_index() const { return index_; }

 private:
  explicit Protocol(System sys) : sys_(std::move(sys)) {}
  Status emit_state(ProtocolObserver& obs, Phase phase, const Relaxed& r, double wall);
  Status finish_cycle(ProtocolObserver& obs, bool complete);
  void finish_job(ProtocolObserver& obs);
  void emit_snapshot(ProtocolObserver& obs, const char* label);
  double strain_centre() const;

  System sys_;
  MeasureParams mp_;
  // Position.
  int cycle_ = 1;
  Phase phase_ = Phase::kLoad;
  std::int64_t index_ = 0, cycle_index_ = 0;
  bool started_ = false, finished_ = false;
  // Accumulated for the cycle's analysis: its loading states, and the last
  // state (the first of the next cycle).
  std::vector<BulkLoadingState> cycle_load_;
  std::vector<double> cycle_load_lw_xx_;  // Love–Weber sigma_xx of the same states
  double last_eps_ = 0, last_sigma_yy_ = 0, last_sigma_xx_ = 0, last_lw_xx_ = 0;  // the latest state
  // The cycle's path so far (CycleRecord::loop_work); known = false after a
  // resume from bytes that lacked it.
  double cycle_eps_start_ = 0, cycle_work_ = 0;
  bool cycle_path_known_ = true;
  // The latest state's measure, for the snapshot that may follow it (its
  // per-grain counts). Not checkpointed: a snapshot follows its state in
  // the same run.
  StateMeasure last_m_;
  // What the cycle's and the job's records gather as states come: the state
  // counts, steps and wall time, and the cycle's final loading state. The
  // fits and the job's totals are added when each ends.
  CycleRecord cycle_tally_;
  JobRecord job_tally_;
  // Stationarity and the job.
  // The consecutive cycles with a Mohr fit up to the latest (a cycle without one restarts it).
  std::vector<double> hist_mu_, hist_porosity_, hist_z_;
  std::optional<int> limit_cycle_;
  double last_mu_m_ = 0;
  bool have_mu_m_ = false;
  std::vector<std::uint64_t> last_angles_;

  // Every checkpointed field, in the order of the bytes (P: Protocol or
  // const Protocol), so that checkpoint() and resume() read one list.
  template <class P, class V>
  static void checkpointed_fields(P& p, std::uint32_t version, V&& v);
};

}  // namespace granlab
