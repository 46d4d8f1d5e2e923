// magcal: what the genetic plane search found (paper/ga.hpp), on its own so
// that a FitReport (report.hpp) can carry it without the GA.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace magcal {

/// What the GA found.
struct GaResult {
  Eigen::Vector3d genes = Eigen::Vector3d(0, 0, 1);  ///< best (a, b, g) of Eq. 18
  double fitness = -1e300;                           ///< its fitness S
  std::vector<double> history;  ///< best fitness after each generation (Fig. 4)
  std::int64_t evaluations = 0;
  double fitness_scale = 1;     ///< the Metropolis normalisation (median |S| of generation 0)
};

}  // namespace magcal
