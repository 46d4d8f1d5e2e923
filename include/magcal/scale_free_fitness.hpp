// magcal scale_free_fitness.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/methods/scale_free.hpp instead.
#pragma once

#include "magcal/methods/scale_free.hpp"
