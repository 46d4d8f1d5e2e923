// magcal coverage.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/quality/coverage.hpp instead.
#pragma once

#include "magcal/quality/coverage.hpp"
