// magcal plane_fit.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/paper/plane_solver.hpp instead.
#pragma once

#include "magcal/paper/plane_solver.hpp"
