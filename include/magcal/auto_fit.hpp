// magcal auto_fit.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/methods/auto.hpp instead.
#pragma once

#include "magcal/methods/auto.hpp"
