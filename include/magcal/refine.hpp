// magcal refine.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/methods/refine.hpp and magcal/methods/noise_frame.hpp instead.
#pragma once

#include "magcal/methods/refine.hpp"
#include "magcal/methods/noise_frame.hpp"
