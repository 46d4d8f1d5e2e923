// magcal fitness.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/paper/fitness.hpp instead.
#pragma once

#include "magcal/paper/fitness.hpp"
