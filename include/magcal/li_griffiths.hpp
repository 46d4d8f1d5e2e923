// magcal li_griffiths.hpp: moved (0.2). This forwarding header is kept for one release;
// include magcal/methods/li_griffiths.hpp instead.
#pragma once

#include "magcal/methods/li_griffiths.hpp"
