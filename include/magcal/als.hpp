// magcal als.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/methods/als.hpp instead.
#pragma once

#include "magcal/methods/als.hpp"
