// magcal: three-axis magnetometer calibration by plane-constrained
// ellipsoid fitting and a genetic plane search (Chen, Lei, Geng).
// Umbrella header: includes the whole public API, in layers:
//   foundation   common, version, result, model (Eq. 4-7), scatter (Eq. 16-17),
//                report (settings and report every fit shares), heading
//   paper/       plane (Eq. 18-20), plane_solver (Eq. 8-21), fitness (Eq. 22-23),
//                ga (Eq. 24, Table 1), paper_fit (fit_plane, fit_ga)
//   methods/     minmax, sphere, li_griffiths, als, residuals, refine,
//                noise_frame, scale_free, reduced2d, auto, registry (fit_method)
//   quality/     coverage, uncertainty, diagnostics (judging a calibration)
#pragma once

#include "magcal/common.hpp"
#include "magcal/version.hpp"
#include "magcal/result.hpp"
#include "magcal/model.hpp"
#include "magcal/scatter.hpp"
#include "magcal/report.hpp"
#include "magcal/heading.hpp"
#include "magcal/paper/plane.hpp"
#include "magcal/paper/plane_solver.hpp"
#include "magcal/paper/fitness.hpp"
#include "magcal/paper/ga.hpp"
#include "magcal/paper/paper_fit.hpp"
#include "magcal/methods/minmax.hpp"
#include "magcal/methods/sphere.hpp"
#include "magcal/methods/li_griffiths.hpp"
#include "magcal/methods/als.hpp"
#include "magcal/methods/residuals.hpp"
#include "magcal/methods/refine.hpp"
#include "magcal/methods/noise_frame.hpp"
#include "magcal/methods/scale_free.hpp"
#include "magcal/methods/reduced2d.hpp"
#include "magcal/quality/coverage.hpp"
#include "magcal/quality/uncertainty.hpp"
#include "magcal/quality/diagnostics.hpp"
#include "magcal/methods/auto.hpp"
#include "magcal/methods/registry.hpp"
// Extern declarations of the compiled instances when magcal::instances is
// linked (MAGCAL_EXTERN_INSTANCES); nothing otherwise.
#include "magcal/instances.hpp"
