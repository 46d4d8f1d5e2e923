// magcal fit.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/paper/paper_fit.hpp instead.
#pragma once

#include "magcal/paper/paper_fit.hpp"
