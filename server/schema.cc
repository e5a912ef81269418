#include "server/schema.h"

#include <string>

namespace granlab::server {

// Conventions: times the server computes with (leases, timings) are unix
// seconds as REAL; human-facing creation times are ISO-8601 UTC text. Job
// status is lower-case text so ad-hoc SQL reads naturally. Numeric columns of
// reported rows are NULL where the worker wrote null (a non-finite value or a
// fit that failed); the full row is always kept in `json`.
// v_states' columns up to wall_s, and v_state_table's: shared by the
// first definitions (migrations 1 and 5) and migration 7, which adds to them.
static const char* kStatesSelect = R"SQL(
SELECT s.job_id AS job_id, s.idx AS idx, s.cycle AS cycle, s.phase AS phase,
       j.mu AS mu, j.polydispersity AS polydispersity, j.angularity AS angularity, j.rotation AS rotation,
       j.seed AS seed,
       s.eps_yy AS eps_yy, s.sigma_yy_mpa AS sigma_yy_mpa, s.sigma_xx_mpa AS sigma_xx_mpa,
       s.sigma_xx_lw_mpa AS sigma_xx_lw_mpa, s.coordination AS coordination,
       s.coordination_no_rattlers AS coordination_no_rattlers, s.porosity AS porosity, s.entropy AS entropy,
       s.mean_overlap AS mean_overlap, s.max_overlap AS max_overlap, s.steps AS steps,
       s.converged AS converged, s.wall_s AS wall_s)SQL";
static const char* kStatesFrom = "\nFROM states s JOIN jobs j ON j.id = s.job_id;\n";
static const char* kStateTableSelect = R"SQL(
SELECT job_id, idx, cycle, phase, mu, polydispersity, angularity,
       CASE WHEN rotation THEN 'true' ELSE 'false' END AS rotation, seed, eps_yy, sigma_yy_mpa,
       sigma_xx_mpa, sigma_xx_lw_mpa, coordination, coordination_no_rattlers, porosity, entropy, mean_overlap,
       max_overlap, steps, CASE WHEN converged THEN 'true' ELSE 'false' END AS converged, wall_s)SQL";

// One row per state with its job's parameters.
static const std::string kStatesView =
    std::string("\nCREATE VIEW v_states AS") + kStatesSelect + ", s.json AS json" + kStatesFrom;

static const char* kV1Tables = R"SQL(
CREATE TABLE users (
  id         INTEGER PRIMARY KEY,
  name       TEXT NOT NULL UNIQUE,
  created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);
-- The built-in admin used for tokenless requests on loopback (--auth auto).
INSERT INTO users(name) VALUES ('local');

-- Only the SHA-256 of a token is stored; the token is shown once at creation.
CREATE TABLE tokens (
  id           INTEGER PRIMARY KEY,
  user_id      INTEGER NOT NULL REFERENCES users(id),
  role         TEXT NOT NULL CHECK (role IN ('user', 'admin', 'worker')),
  sha256       TEXT NOT NULL UNIQUE,
  created_at   TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
  last_used_at TEXT
);

CREATE TABLE sweeps (
  id           INTEGER PRIMARY KEY,
  name         TEXT NOT NULL,
  owner_id     INTEGER NOT NULL REFERENCES users(id),
  spec_json    TEXT NOT NULL,
  code_version TEXT NOT NULL,
  created_at   TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);
CREATE INDEX sweeps_owner ON sweeps(owner_id);

CREATE TABLE jobs (
  id               INTEGER PRIMARY KEY,
  scene_json       TEXT NOT NULL,       -- Scene::canonical()
  scene_hash       TEXT NOT NULL,       -- SHA-256 of scene_json (covers the seed)
  seed             INTEGER NOT NULL,
  code_version     TEXT NOT NULL,       -- GRANLAB_GIT of the server that queued it
  mu               REAL NOT NULL,
  polydispersity   REAL NOT NULL,
  angularity       REAL NOT NULL,
  rotation         INTEGER NOT NULL,
  cycles_planned   INTEGER NOT NULL,
  until_stationary INTEGER NOT NULL,
  states_per_cycle REAL NOT NULL,       -- estimate, for the ETA
  status           TEXT NOT NULL DEFAULT 'queued'
                   CHECK (status IN ('queued', 'running', 'done', 'failed', 'cancelled')),
  attempts         INTEGER NOT NULL DEFAULT 0,  -- leases lost (expired) so far
  worker_host      TEXT NOT NULL DEFAULT '',
  worker_id        TEXT NOT NULL DEFAULT '',
  leased_by        TEXT NOT NULL DEFAULT '',    -- user name of the worker credential
  lease_id         INTEGER,
  lease_expires    REAL,
  created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
  started_at       REAL,
  finished_at      REAL,
  -- Kept current with every stored state, so listings need no aggregate.
  states_done      INTEGER NOT NULL DEFAULT 0,
  last_idx         INTEGER NOT NULL DEFAULT -1,
  last_cycle       INTEGER NOT NULL DEFAULT 0,
  last_eps_yy      REAL,
  last_sigma_yy_mpa REAL,
  state_wall_s     REAL NOT NULL DEFAULT 0,
  limit_cycle      INTEGER,
  job_json         TEXT,                -- the final "job" row
  profile_json     TEXT,
  error            TEXT NOT NULL DEFAULT '',
  changed_seq      INTEGER NOT NULL DEFAULT 0,
  UNIQUE (scene_hash, code_version)    -- de-duplication of identical jobs
);
CREATE INDEX jobs_status ON jobs(status, id);

-- Many-to-many: an identical job is shared by every sweep that asked for it.
CREATE TABLE sweep_jobs (
  sweep_id INTEGER NOT NULL REFERENCES sweeps(id),
  job_id   INTEGER NOT NULL REFERENCES jobs(id),
  PRIMARY KEY (sweep_id, job_id)
) WITHOUT ROWID;
CREATE INDEX sweep_jobs_job ON sweep_jobs(job_id, sweep_id);

CREATE TABLE states (
  job_id                   INTEGER NOT NULL REFERENCES jobs(id),
  idx                      INTEGER NOT NULL,
  cycle                    INTEGER NOT NULL,
  phase                    TEXT NOT NULL CHECK (phase IN ('load', 'unload')),
  eps_yy                   REAL,
  sigma_yy_mpa             REAL,
  sigma_xx_mpa             REAL,
  sigma_xx_lw_mpa          REAL,
  coordination             REAL,
  coordination_no_rattlers REAL,
  porosity                 REAL,
  entropy                  REAL,
  mean_overlap             REAL,
  max_overlap              REAL,
  steps                    INTEGER NOT NULL,
  converged                INTEGER NOT NULL,
  wall_s                   REAL NOT NULL,
  json                     TEXT NOT NULL,
  seq                      INTEGER NOT NULL,
  PRIMARY KEY (job_id, idx)
) WITHOUT ROWID;

CREATE TABLE cycles (
  job_id       INTEGER NOT NULL REFERENCES jobs(id),
  cycle        INTEGER NOT NULL,
  mu_m         REAL,
  cohesion_mpa REAL,
  mu_m_c0      REAL,
  k_final_mpa  REAL,
  k0_mpa       REAL,
  a_mpa        REAL,
  alpha        REAL,
  coordination REAL,
  porosity     REAL,
  entropy      REAL,
  complete     INTEGER NOT NULL,
  stationary   INTEGER NOT NULL,
  json         TEXT NOT NULL,
  seq          INTEGER NOT NULL,
  PRIMARY KEY (job_id, cycle)
) WITHOUT ROWID;

CREATE TABLE histograms (
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  idx    INTEGER NOT NULL,
  kind   TEXT NOT NULL CHECK (kind IN ('angle', 'overlap')),
  counts TEXT NOT NULL,   -- JSON array
  PRIMARY KEY (job_id, idx, kind)
) WITHOUT ROWID;

-- The latest checkpoint per job.
CREATE TABLE checkpoints (
  job_id     INTEGER PRIMARY KEY REFERENCES jobs(id),
  next_index INTEGER NOT NULL,
  data       BLOB NOT NULL,
  seq        INTEGER NOT NULL,
  created_at REAL NOT NULL
);

-- One row per job: its parameters and the limit cycle's results (the last
-- stored cycle while no limit cycle is known).
CREATE VIEW v_job_summary AS
SELECT j.id AS job_id, j.status AS status,
       j.mu AS mu, j.polydispersity AS polydispersity, j.angularity AS angularity, j.rotation AS rotation,
       j.seed AS seed, j.scene_hash AS scene_hash, j.code_version AS code_version,
       c.cycle AS summary_cycle,
       c.mu_m AS mu_m, c.cohesion_mpa AS cohesion_mpa, c.k_final_mpa AS k_final_mpa, c.alpha AS alpha,
       c.coordination AS coordination, c.porosity AS porosity, c.entropy AS entropy,
       j.limit_cycle AS limit_cycle
FROM jobs j
LEFT JOIN cycles c ON c.job_id = j.id AND c.cycle = COALESCE(
  j.limit_cycle, (SELECT MAX(c2.cycle) FROM cycles c2 WHERE c2.job_id = j.id));

)SQL";

// Snapshots (dem/snapshot.h): positions, radii and contact forces
// at a few states per cycle, for pictures. Keyed by the state they picture;
// a rewound job loses the snapshots of the states it loses.
static const char* kV2 = R"SQL(
CREATE TABLE snapshots (
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  idx    INTEGER NOT NULL,            -- the pictured state's index
  cycle  INTEGER NOT NULL,
  label  TEXT NOT NULL CHECK (label IN ('start', 'final_load', 'end')),
  json   TEXT NOT NULL,               -- the "snapshot" row
  seq    INTEGER NOT NULL,
  PRIMARY KEY (job_id, idx)
) WITHOUT ROWID;
)SQL";

// v_cycle_table's columns as migration 5 made them (migration 8 adds to them).
static const char* const kCycleTableSelect = R"SQL(
SELECT c.job_id AS job_id, c.cycle AS cycle, j.mu AS mu, j.polydispersity AS polydispersity,
       j.angularity AS angularity, CASE WHEN j.rotation THEN 'true' ELSE 'false' END AS rotation,
       j.seed AS seed, c.mu_m AS mu_m,
       c.cohesion_mpa AS cohesion_mpa, c.mu_m_c0 AS mu_m_c0, c.k_final_mpa AS k_final_mpa, c.k0_mpa AS k0_mpa,
       c.a_mpa AS a_mpa, c.alpha AS alpha, c.coordination AS coordination, c.porosity AS porosity,
       c.entropy AS entropy, CASE WHEN c.complete THEN 'true' ELSE 'false' END AS complete,
       CASE WHEN c.stationary THEN 'true' ELSE 'false' END AS stationary)SQL";
static const char* const kCycleTableFrom = "\nFROM cycles c JOIN jobs j ON j.id = c.job_id;\n";

// The CLI's `table states` and `table cycles` (and the dashboard's and the
// Python reader's): one definition of their columns, booleans as text.
static const std::string kV5 = std::string("\nCREATE VIEW v_state_table AS") + kStateTableSelect +
                               "\nFROM v_states;\n\nCREATE VIEW v_cycle_table AS" + kCycleTableSelect +
                               kCycleTableFrom;


// Jobs keyed by their physics version (common/physics_key.cmake) instead of
// the build that queued them: de-duplication and leases match across builds
// that compute the same numbers. code_version stays, as provenance (the
// server build that queued the job); worker_build is the build of the worker
// that holds or last held the lease. Existing jobs keep their build id as
// their physics version, so workers of that build still find them. A table
// rebuild because the UNIQUE constraint changes; the views that read jobs are
// dropped first and recreated unchanged (v_job_summary gains the two columns).
// v_job_summary's columns as migration 6 made them (migration 8 adds to them).
static const char* const kJobSummarySelect = R"SQL(
SELECT j.id AS job_id, j.status AS status,
       j.mu AS mu, j.polydispersity AS polydispersity, j.angularity AS angularity, j.rotation AS rotation,
       j.seed AS seed, j.scene_hash AS scene_hash, j.code_version AS code_version,
       c.cycle AS summary_cycle,
       c.mu_m AS mu_m, c.cohesion_mpa AS cohesion_mpa, c.k_final_mpa AS k_final_mpa, c.alpha AS alpha,
       c.coordination AS coordination, c.porosity AS porosity, c.entropy AS entropy,
       j.limit_cycle AS limit_cycle, j.physics_version AS physics_version, j.worker_build AS worker_build)SQL";
static const char* const kJobSummaryFrom = R"SQL(
FROM jobs j
LEFT JOIN cycles c ON c.job_id = j.id AND c.cycle = COALESCE(
  j.limit_cycle, (SELECT MAX(c2.cycle) FROM cycles c2 WHERE c2.job_id = j.id));
)SQL";

static const std::string kV6 = std::string(R"SQL(
DROP VIEW v_cycle_table;
DROP VIEW v_state_table;
DROP VIEW v_states;
DROP VIEW v_job_summary;
CREATE TABLE jobs_v6 (
  id               INTEGER PRIMARY KEY,
  scene_json       TEXT NOT NULL,
  scene_hash       TEXT NOT NULL,
  seed             INTEGER NOT NULL,
  code_version     TEXT NOT NULL,       -- the build (git describe) of the server that queued it
  mu               REAL NOT NULL,
  polydispersity   REAL NOT NULL,
  angularity       REAL NOT NULL,
  rotation         INTEGER NOT NULL,
  cycles_planned   INTEGER NOT NULL,
  until_stationary INTEGER NOT NULL,
  states_per_cycle REAL NOT NULL,
  status           TEXT NOT NULL DEFAULT 'queued'
                   CHECK (status IN ('queued', 'running', 'done', 'failed', 'cancelled')),
  attempts         INTEGER NOT NULL DEFAULT 0,
  worker_host      TEXT NOT NULL DEFAULT '',
  worker_id        TEXT NOT NULL DEFAULT '',
  leased_by        TEXT NOT NULL DEFAULT '',
  lease_id         INTEGER,
  lease_expires    REAL,
  created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
  started_at       REAL,
  finished_at      REAL,
  states_done      INTEGER NOT NULL DEFAULT 0,
  last_idx         INTEGER NOT NULL DEFAULT -1,
  last_cycle       INTEGER NOT NULL DEFAULT 0,
  last_eps_yy      REAL,
  last_sigma_yy_mpa REAL,
  state_wall_s     REAL NOT NULL DEFAULT 0,
  limit_cycle      INTEGER,
  job_json         TEXT,
  profile_json     TEXT,
  error            TEXT NOT NULL DEFAULT '',
  changed_seq      INTEGER NOT NULL DEFAULT 0,
  confirmed        INTEGER NOT NULL DEFAULT 0,
  unheard_leases   INTEGER NOT NULL DEFAULT 0,
  physics_version  TEXT NOT NULL,       -- what determines its numbers; the de-duplication and lease key
  worker_build     TEXT NOT NULL DEFAULT '',
  UNIQUE (scene_hash, physics_version)
);
INSERT INTO jobs_v6 SELECT *, code_version, '' FROM jobs;
DROP TABLE jobs;
ALTER TABLE jobs_v6 RENAME TO jobs;
CREATE INDEX jobs_status ON jobs(status, physics_version, id);
)SQL") + "\nCREATE VIEW v_job_summary AS" + kJobSummarySelect + kJobSummaryFrom;

// The fabric and force anisotropies and the measures beside them
// (docs/physics.md, Measurements) as columns of v_states and of the states
// table, read from each row's JSON: rows stored before them have NULL there.
static const std::vector<const char*> kStateExtras = {
    "sigma_xy_lw_mpa", "k0",  "mechanical_coordination", "rattler_fraction", "a_c",          "theta_c_deg",
    "a_n",             "theta_n_deg", "a_t",             "theta_t_deg",      "a_l",          "theta_l_deg",
    "q_over_p_sff",    "q_over_p_lw", "sliding_fraction", "strong_share"};
// The columns migration 8 adds to v_cycle_table.
static const std::vector<const char*> kCycleExtras = {"a_c", "a_n", "a_t", "q_over_p_sff", "loop_work_mj_m3",
                                                       "strain_ratchet"};
static const std::string kV7 = [] {
  std::string extract, plain;
  for (const char* k : kStateExtras) {
    extract += std::string(",\n       json_extract(s.json, '$.") + k + "') AS " + k;
    plain += std::string(", ") + k;
  }
  return std::string("DROP VIEW v_state_table;\nDROP VIEW v_states;\nCREATE VIEW v_states AS") + kStatesSelect +
         extract + ",\n       s.json AS json" + kStatesFrom + "\nCREATE VIEW v_state_table AS" + kStateTableSelect +
         plain + "\nFROM v_states;\n";
}();

// The cycle's path (loop work, strain ratchet) and the final loading state's
// anisotropies as columns of the cycles table, and the anisotropies in the
// job summary, read from each cycle row's JSON (NULL for rows stored before).
static const std::string kV8 = [] {
  auto extracts = [](const std::vector<const char*>& keys, const char* table) {
    std::string out;
    for (const char* k : keys) out += std::string(",\n       json_extract(") + table + ".json, '$." + k + "') AS " + k;
    return out;
  };
  return std::string("DROP VIEW v_cycle_table;\nDROP VIEW v_job_summary;\nCREATE VIEW v_cycle_table AS") +
         kCycleTableSelect + extracts(kCycleExtras, "c") + kCycleTableFrom + "CREATE VIEW v_job_summary AS" +
         kJobSummarySelect + extracts({"a_c", "a_n", "a_t"}, "c") + kJobSummaryFrom;
}();

static const std::string kV1 = std::string(kV1Tables) + kStatesView;
// The views below read jobs too; migration 6 recreates them as they were.
static const std::string kV6All = std::string(kV6) + kStatesView + kV5;

const std::vector<const char*>& state_json_columns() { return kStateExtras; }
const std::vector<const char*>& cycle_json_columns() { return kCycleExtras; }

const std::vector<Migration>& migrations() {
  static const std::vector<Migration> kAll = {
      {1, "initial schema: users, tokens, sweeps, jobs, sweep_jobs, states, cycles, histograms, checkpoints, views",
       kV1.c_str()},
      {2, "snapshots: positions, radii and contact forces at chosen states", kV2},
      // A shared job is cancelled per sweep: the job stops only when no
      // sweep that still wants it is left (Store::cancel_sweep).
      {3, "sweep_jobs.cancelled_by: who withdrew a sweep's claim on a shared job",
       "ALTER TABLE sweep_jobs ADD COLUMN cancelled_by TEXT;"},
      // A lease that expires before its first heartbeat most likely lost its
      // reply: it is not counted as an attempt (Store::expire_leases), and a
      // worker asking again gets the same grant (Store::lease).
      {4, "jobs.confirmed and jobs.unheard_leases: leases whose reply was lost are not counted as attempts",
       "ALTER TABLE jobs ADD COLUMN confirmed INTEGER NOT NULL DEFAULT 0;"
       "ALTER TABLE jobs ADD COLUMN unheard_leases INTEGER NOT NULL DEFAULT 0;"},
      {5, "v_state_table and v_cycle_table: the states and cycles tables as the CLI and the Python reader print them",
       kV5.c_str()},
      {6, "jobs.physics_version (the de-duplication and lease key) and jobs.worker_build", kV6All.c_str(), true},
      {7, "v_states and v_state_table: the fabric and force anisotropies, Z_m, K0, sigma_xy and the sliding fraction",
       kV7.c_str()},
      {8, "v_cycle_table and v_job_summary: loop work, strain ratchet and the final loading state's a_c, a_n, a_t",
       kV8.c_str()},
  };
  return kAll;
}

}  // namespace granlab::server
