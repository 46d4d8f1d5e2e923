// magcal uncertainty.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/quality/uncertainty.hpp instead.
#pragma once

#include "magcal/quality/uncertainty.hpp"
