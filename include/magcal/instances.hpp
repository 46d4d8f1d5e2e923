// magcal: the compiled instances of the fit entry points (CMake target
// magcal::instances, option MAGCAL_BUILD_INSTANCES).
//
// Header-only use instantiates every fit in the translation unit that calls
// it, which costs tens of seconds of compile time per entry point and
// Scalar. Linking magcal::instances defines MAGCAL_EXTERN_INSTANCES (through
// the target's interface): this header then declares the instances below
// `extern`, so a consumer's translation units only parse the headers and the
// linker takes the compiled code from the library. Calls with other sample
// types than those listed still work header-only.
//
// Two lists, X-macros over the instance's Scalar S and sample type M:
//   MAGCAL_INSTANCES_SCALAR(EXT, S)       entry points on a ConditionedScatter,
//                                         the plane solver, the fitness, the GA
//   MAGCAL_INSTANCES_SAMPLES(EXT, S, M)   entry points on N x 3 samples of type M
// and three groups of sample types (MAGCAL_INSTANCE_SAMPLES in CMake), each
// for S = double and float:
//   xd:  Eigen::MatrixXd
//   xf:  Eigen::MatrixXf
//   map: magcal::SampleMap<double> and SampleMap<float> (strided views, what
//        the Python binding passes)
// A new fit entry point joins the list here; tests/cpp/instances.test.cpp
// instantiates both lists once more to check that they compile.
#pragma once

#include "magcal/methods/registry.hpp"
#include "magcal/quality/coverage.hpp"

#define MAGCAL_INSTANCES_SCALAR(EXT, S)                                                          \
  EXT template class ScatterAccumulator<S>;                                                      \
  EXT template class PlaneSolver<S>;                                                             \
  EXT template void PlaneSolver<S>::lambda_batch<double>(const Eigen::Vector3d*, S*, int, bool*) \
      const;                                                                                     \
  EXT template bool is_real_ellipsoid<S>(const Vector10<S>&);                                    \
  EXT template class PaperFitness<S>;                                                            \
  EXT template Result<PlaneSolution<S>> solve_plane_reference<S>(const ConditionedScatter<S>&,  \
                                                                 const Plane<S>&);              \
  EXT template Result<Calibration<S>> ellipsoid_to_calibration<S>(const Vector10<S>&, S);       \
  EXT template Result<GaResult> run_ga<PaperFitness<S>, SerialBackend>(                          \
      const PaperFitness<S>&, const GaSettings&, const SerialBackend&);                          \
  EXT template Result<GaResult> run_ga<PaperFitness<S>, OmpBackend>(                             \
      const PaperFitness<S>&, const GaSettings&, const OmpBackend&);                             \
  EXT template Result<GaResult> run_ga<PaperFitness<S>>(const PaperFitness<S>&,                  \
                                                        const GaSettings&);                      \
  EXT template Result<FitReport<S>> fit_plane<S>(const ConditionedScatter<S>&, const Plane<S>&,  \
                                                 const FitSettings&);                            \
  EXT template Result<FitReport<S>> fit_ga<S>(const ConditionedScatter<S>&, const GaSettings&,   \
                                              const FitSettings&);                               \
  EXT template Result<FitReport<S>> fit_sphere<S>(const ConditionedScatter<S>&,                  \
                                                  const FitSettings&);                           \
  EXT template Result<FitReport<S>> fit_li_griffiths<S>(const ConditionedScatter<S>&,            \
                                                        const FitSettings&);                     \
  EXT template Result<AlsSolution<S>> solve_als<S>(const ConditionedScatter<S>&,                 \
                                                   const AlsSettings&);                          \
  EXT template Result<FitReport<S>> fit_als<S>(const ConditionedScatter<S>&, const FitSettings&, \
                                               const AlsSettings&);                              \
  EXT template Result<FitReport<S>> fit_ga_scale_free<S>(const ConditionedScatter<S>&,           \
                                                         const GaSettings&, const FitSettings&,  \
                                                         PlaneQuality, bool);                    \
  EXT template Error check_not_planar<S>(const ConditionedScatter<S>&);

#define MAGCAL_INSTANCES_SAMPLES_STABLE(EXT, S, M)                                               \
  EXT template Result<ConditionedScatter<S>> condition_samples<S, M>(                            \
      const Eigen::MatrixBase<M>&);                                                              \
  EXT template NormStats<S> norm_stats<S, M>(const Calibration<S>&, const Eigen::MatrixBase<M>&);\
  EXT template Result<FitReport<S>> fit_plane<S, M>(const Eigen::MatrixBase<M>&, const Plane<S>&,\
                                                    const FitSettings&);                         \
  EXT template Result<FitReport<S>> fit_ga<S, M>(const Eigen::MatrixBase<M>&, const GaSettings&, \
                                                 const FitSettings&);                            \
  EXT template Result<FitReport<S>> fit_minmax<S, M>(const Eigen::MatrixBase<M>&,                \
                                                     const FitSettings&);                        \
  EXT template Result<FitReport<S>> fit_sphere<S, M>(const Eigen::MatrixBase<M>&,                \
                                                     const FitSettings&);                        \
  EXT template Result<FitReport<S>> fit_diagonal<S, M>(const Eigen::MatrixBase<M>&,              \
                                                       const FitSettings&);                      \
  EXT template Result<FitReport<S>> fit_li_griffiths<S, M>(const Eigen::MatrixBase<M>&,          \
                                                           const FitSettings&);                  \
  EXT template Result<FitReport<S>> fit_als<S, M>(const Eigen::MatrixBase<M>&,                   \
                                                  const FitSettings&, const AlsSettings&);       \
  EXT template Result<FitReport<S>> fit_ga_scale_free<S, M>(                                     \
      const Eigen::MatrixBase<M>&, const GaSettings&, const FitSettings&, PlaneQuality, bool);   \
  EXT template Result<RefineResult<S>> refine<S, M>(const Eigen::MatrixBase<M>&,                 \
                                                    const Calibration<S>&,                       \
                                                    const RefineSettings&);                      \
  EXT template Result<FitReport<S>> fit_refined<S, M>(const Eigen::MatrixBase<M>&,               \
                                                      const Calibration<S>&,                     \
                                                      const RefineSettings&);                    \
  EXT template NoiseFrameComparison<S> compare_noise_frames<S, M>(                               \
      const Eigen::MatrixBase<M>&, const Calibration<S>&, const Calibration<S>&);                \
  EXT template CellCoverage<S> coverage_cells<S, M>(const Eigen::MatrixBase<M>&,                 \
                                                    const Calibration<S>&);                      \
  EXT template Result<Calibration2D<S>> fit_reduced_2d<S, M>(const Eigen::MatrixBase<M>&, S);

// The pipeline and its judge.
#define MAGCAL_INSTANCES_SAMPLES_PIPELINE(EXT, S, M)                                             \
  EXT template Result<RefineResult<S>> evaluate_refinement<S, M>(                                \
      const Eigen::MatrixBase<M>&, const Calibration<S>&, const RefineSettings&);                \
  EXT template Diagnostics<S> diagnose<S, M>(const Eigen::MatrixBase<M>&, const Calibration<S>&, \
                                             const DiagnoseInputs<S>&,                           \
                                             const DiagnosticsSettings&);                        \
  EXT template Diagnostics<S> diagnose<S, M>(const Eigen::MatrixBase<M>&, const AutoFit<S>&,     \
                                             const DiagnosticsSettings&);                        \
  EXT template Result<AutoFit<S>> run_auto<S, M>(const Eigen::MatrixBase<M>&,                    \
                                                 const AutoSettings&);                           \
  EXT template Result<FitReport<S>> fit_auto<S, M>(const Eigen::MatrixBase<M>&,                  \
                                                   const FitSettings&);                          \
  EXT template Result<MethodFit<S>> fit_method<S, M>(const Eigen::MatrixBase<M>&, Method,        \
                                                     const MethodSettings&);                     \
  EXT template Result<MethodFit<S>> fit_method<S, M>(const Eigen::MatrixBase<M>&, const char*,   \
                                                     const MethodSettings&);

#define MAGCAL_INSTANCES_SAMPLES(EXT, S, M)   \
  MAGCAL_INSTANCES_SAMPLES_STABLE(EXT, S, M)  \
  MAGCAL_INSTANCES_SAMPLES_PIPELINE(EXT, S, M)

#define MAGCAL_INSTANCES_XD(EXT)                                  \
  MAGCAL_INSTANCES_SAMPLES(EXT, double, Eigen::MatrixXd)          \
  MAGCAL_INSTANCES_SAMPLES(EXT, float, Eigen::MatrixXd)

#define MAGCAL_INSTANCES_XF(EXT)                                  \
  MAGCAL_INSTANCES_SAMPLES(EXT, float, Eigen::MatrixXf)           \
  MAGCAL_INSTANCES_SAMPLES(EXT, double, Eigen::MatrixXf)

#define MAGCAL_INSTANCES_MAP(EXT)                                 \
  MAGCAL_INSTANCES_SAMPLES(EXT, double, SampleMap<double>)        \
  MAGCAL_INSTANCES_SAMPLES(EXT, double, SampleMap<float>)         \
  MAGCAL_INSTANCES_SAMPLES(EXT, float, SampleMap<double>)         \
  MAGCAL_INSTANCES_SAMPLES(EXT, float, SampleMap<float>)

#if defined(MAGCAL_EXTERN_INSTANCES)
namespace magcal {
MAGCAL_INSTANCES_SCALAR(extern, double)
MAGCAL_INSTANCES_SCALAR(extern, float)
#if defined(MAGCAL_EXTERN_INSTANCES_XD)
MAGCAL_INSTANCES_XD(extern)
#endif
#if defined(MAGCAL_EXTERN_INSTANCES_XF)
MAGCAL_INSTANCES_XF(extern)
#endif
#if defined(MAGCAL_EXTERN_INSTANCES_MAP)
MAGCAL_INSTANCES_MAP(extern)
#endif
}  // namespace magcal
#endif
