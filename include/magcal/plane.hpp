// magcal plane.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/paper/plane.hpp instead.
#pragma once

#include "magcal/paper/plane.hpp"
