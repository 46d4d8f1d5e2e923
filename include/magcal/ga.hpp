// magcal ga.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/paper/ga.hpp instead.
#pragma once

#include "magcal/paper/ga.hpp"
