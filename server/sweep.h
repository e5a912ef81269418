// A SweepSpec, validated field by field and expanded into jobs.
//
// Jobs = product(mu) x polydispersity x angularity x rotation x seeds; an
// empty axis takes that key from base_scene_json (or the scene default). Each
// job's scene is base_scene_json overridden by its axis values, its seed and
// the sweep's cycles, built with granlab::Scene::from_json so the server and
// the worker agree on every range. The first failing field is reported as
// INVALID_ARGUMENT text naming it, e.g. "spec.mu[2] = -1: scene field 'mu'
// = -1: must be finite and in [0, 10]"; nothing is stored.
//
// Interpretation of proto3 zeros (an unset field is 0): seeds = 0 means one
// seed, first_seed = 0 means 1, cycles = 0 means the base scene's cycles
// (required to be 0 with until_stationary).
#pragma once

#include <vector>

#include "common/status.h"
#include "granlab.pb.h"
#include "server/store.h"

namespace granlab::server {

struct SweepLimits {
  int max_jobs = 10000;          // --max-jobs-per-sweep
  int max_seeds = 1000;
  size_t max_name_chars = 200;
  size_t max_base_scene_bytes = 64 * 1024;
};

Result<std::vector<NewJob>> expand_sweep(const granlab::v1::SweepSpec& spec, const SweepLimits& limits);

}  // namespace granlab::server
