// magcal diagnostics.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/quality/diagnostics.hpp instead.
#pragma once

#include "magcal/quality/diagnostics.hpp"
