// magcal baselines.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/methods/minmax.hpp and magcal/methods/sphere.hpp instead.
#pragma once

#include "magcal/methods/minmax.hpp"
#include "magcal/methods/sphere.hpp"
