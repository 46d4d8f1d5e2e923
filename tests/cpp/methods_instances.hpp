// Explicit-instantiation declarations of the method entry points on
// Eigen::MatrixXd samples, for double and float (compile time: each heavy
// template is compiled once, in instances_methods_{double,float}.test.cpp,
// instead of in every methods_*.test.cpp that calls it).
#pragma once

#include <Eigen/Core>

#include <magcal/methods/registry.hpp>

#define MAGCAL_TEST_INSTANCES_METHODS(EXT, S)                                                   \
  EXT template Result<FitReport<S>> fit_minmax<S, Eigen::MatrixXd>(                            \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const FitSettings&);                           \
  EXT template Result<FitReport<S>> fit_sphere<S, Eigen::MatrixXd>(                            \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const FitSettings&);                           \
  EXT template Result<FitReport<S>> fit_li_griffiths<S, Eigen::MatrixXd>(                      \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const FitSettings&);                           \
  EXT template Result<FitReport<S>> fit_als<S, Eigen::MatrixXd>(                               \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const FitSettings&, const AlsSettings&);       \
  EXT template Result<FitReport<S>> fit_ga_scale_free<S, Eigen::MatrixXd>(                     \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const GaSettings&, const FitSettings&,         \
      PlaneQuality, bool);                                                                     \
  EXT template Result<RefineResult<S>> refine<S, Eigen::MatrixXd>(                             \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const Calibration<S>&, const RefineSettings&); \
  EXT template Result<FitReport<S>> fit_refined<S, Eigen::MatrixXd>(                           \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const Calibration<S>&, const RefineSettings&); \
  EXT template Result<Calibration2D<S>> fit_reduced_2d<S, Eigen::MatrixXd>(                    \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, S);                                           \
  EXT template Result<AutoFit<S>> run_auto<S, Eigen::MatrixXd>(                                \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const AutoSettings&);                         \
  EXT template Result<FitReport<S>> fit_auto<S, Eigen::MatrixXd>(                              \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const FitSettings&);                           \
  EXT template Result<RefineResult<S>> evaluate_refinement<S, Eigen::MatrixXd>(                \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const Calibration<S>&, const RefineSettings&); \
  EXT template Diagnostics<S> diagnose<S, Eigen::MatrixXd>(                                    \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const Calibration<S>&,                         \
      const DiagnoseInputs<S>&, const DiagnosticsSettings&);                                   \
  EXT template Diagnostics<S> diagnose<S, Eigen::MatrixXd>(                                    \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const AutoFit<S>&, const DiagnosticsSettings&); \
  EXT template Result<MethodFit<S>> fit_method<S, Eigen::MatrixXd>(                            \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, Method, const MethodSettings&);                \
  EXT template Result<MethodFit<S>> fit_method<S, Eigen::MatrixXd>(                            \
      const Eigen::MatrixBase<Eigen::MatrixXd>&, const char*, const MethodSettings&);

namespace magcal {
MAGCAL_TEST_INSTANCES_METHODS(extern, double)
MAGCAL_TEST_INSTANCES_METHODS(extern, float)
}  // namespace magcal
