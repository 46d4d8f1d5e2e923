// magcal reduced2d.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/methods/reduced2d.hpp instead.
#pragma once

#include "magcal/methods/reduced2d.hpp"
