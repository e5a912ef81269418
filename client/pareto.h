// Pareto front of (cost, error) points, both minimised: the settings for
// which no other setting is at least as cheap and at least as accurate and
// strictly better in one of the two. Used by the accuracy study's plots.
#pragma once

#include <cstddef>
#include <vector>

namespace granlab::cli {

struct CostError {
  double cost = 0;
  double error = 0;
};

// on_front[i] for every point; points with a non-finite coordinate are never
// on the front and never dominate. Equal points are all on the front.
std::vector<bool> pareto_front(const std::vector<CostError>& points);

// Indices of the front, sorted by increasing cost (so a staircase can be drawn).
std::vector<std::size_t> pareto_indices(const std::vector<CostError>& points);

}  // namespace granlab::cli
