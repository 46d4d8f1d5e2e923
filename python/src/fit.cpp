// magcal Python bindings: the fitting entry points (magcal::fit_plane,
// magcal::fit_ga, magcal::fit_method) and their report.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "kernels_methods.hpp"
#include "magcal/paper/paper_fit.hpp"

namespace magcal_py {

namespace {

/// magcal::FitReport<Scalar> in double, whatever Scalar computed it.
struct FitReport {
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double field = 1;
  Eigen::Vector3d plane_normal = Eigen::Vector3d(0, 0, 1);
  double lambda = 0;
  Eigen::Matrix<double, 10, 1> k = Eigen::Matrix<double, 10, 1>::Zero();
  std::int64_t n_samples = 0;
  double norm_mean = 0, norm_std = 0, norm_spread = 0;
  bool norm_exact = false;
  std::vector<double> fitness_history;
  std::int64_t ga_evaluations = 0;
  double ga_fitness = 0;
  std::string dtype = "float64";
  // magcal::diagnose (fit_method(..., diagnose=True) only).
  std::string verdict;
  std::string reason;
  std::map<std::string, double> diagnosis;
  // magcal::AutoFit::model (fit_method(..., "auto") only).
  std::string model;
  bool polished = false;
  std::string noise_frame;  // AutoFit::noise_frame (auto, refined model only)
  // AutoFit::noise_frames (compare_noise_frames); noise_frame_tested false
  // when no comparison was made.
  bool noise_frame_tested = false;
  double sensor_cost = 0, field_cost = 0, noise_frame_log_lr = 0, noise_frame_z = 0;
};

template <class S>
FitReport to_python(const magcal::FitReport<S>& r) {
  FitReport o;
  o.G = r.calibration.G.template cast<double>();
  o.b = r.calibration.b.template cast<double>();
  o.field = static_cast<double>(r.calibration.field);
  o.plane_normal = r.plane.normal.template cast<double>();
  o.lambda = static_cast<double>(r.lambda);
  o.k = r.k.template cast<double>();
  o.n_samples = r.n_samples;
  o.norm_mean = static_cast<double>(r.norm.mean);
  o.norm_std = static_cast<double>(r.norm.std);
  o.norm_spread = static_cast<double>(r.norm.spread());
  o.norm_exact = r.norm_exact;
  o.fitness_history = r.ga.history;
  o.ga_evaluations = r.ga.evaluations;
  o.ga_fitness = r.ga.history.empty() ? 0.0 : r.ga.fitness;
  o.dtype = sizeof(S) == sizeof(float) ? "float32" : "float64";
  return o;
}

template <class S>
FitReport to_python(const MethodFit<S>& r) {
  FitReport o = to_python(r.report);
  if (r.is_auto) o.model = magcal::auto_model_name(r.model);
  o.polished = r.polished;
  if (r.is_auto && r.model == magcal::AutoModel::refined)
    o.noise_frame = magcal::noise_frame_name(r.noise_frame);
  const magcal::NoiseFrameComparison<S>& nf = r.noise_frames;
  o.noise_frame_tested = nf.ok;
  o.sensor_cost = static_cast<double>(nf.sensor_cost);
  o.field_cost = static_cast<double>(nf.field_cost);
  o.noise_frame_log_lr = static_cast<double>(nf.log_likelihood_ratio);
  o.noise_frame_z = static_cast<double>(nf.z);
  if (!r.diagnosed) return o;
  const magcal::Diagnostics<S>& d = r.diagnostics;
  o.verdict = magcal::verdict_name(d.verdict);
  o.reason = d.reason;
  auto& m = o.diagnosis;
  m["flatness"] = static_cast<double>(d.flatness);
  m["thickness"] = static_cast<double>(d.thickness);
  m["cells_hit"] = d.cells_hit;
  m["cells_total"] = d.cells_total;
  m["residual_rms"] = static_cast<double>(d.residual_rms);
  m["residual_relative"] = static_cast<double>(d.residual_relative);
  m["radius"] = static_cast<double>(d.radius);
  m["noise_sigma"] = static_cast<double>(d.noise_sigma);
  m["condition"] = static_cast<double>(d.condition);
  m["disagreement"] = static_cast<double>(d.disagreement);
  m["heading_rms_deg"] = static_cast<double>(d.heading_rms_deg);
  return o;
}

magcal::FitSettings make_options(double field, const std::string& path) {
  magcal::FitSettings opt;
  opt.field = field;
  if (path == "fast") {
    opt.path = magcal::PlanePath::fast;
  } else if (path == "reference") {
    opt.path = magcal::PlanePath::reference;
  } else {
    throw py::value_error("path must be 'fast' or 'reference', got '" + path + "'");
  }
  return opt;
}

/// Runs a C++ fit (kernels.hpp) on the samples in float or double, without
/// the GIL: fit(X, Scalar{}) returns magcal::Result<magcal::FitReport<Scalar>>.
template <class Fit>
FitReport run(const Rows& rows, bool float32, Fit&& fit) {
  return rows.visit([&](const auto& X) {
    if (float32) {
      auto r = [&] {
        py::gil_scoped_release nogil;
        return fit(X, float{});
      }();
      return to_python(value_or_raise(r));
    }
    auto r = [&] {
      py::gil_scoped_release nogil;
      return fit(X, double{});
    }();
    return to_python(value_or_raise(r));
  });
}

const char* const kFitPlaneDoc = R"doc(Ellipsoid fit on a fixed intersecting plane (magcal::fit_plane, Eq. 8-21).

Parameters
----------
samples : array_like, shape (N, 3)
    Raw magnetometer samples, one per row (float32/float64 are read in
    place in any memory order; integers are converted).
normal : array_like, shape (3,)
    The plane's (a, b, g) of Eq. 18; the branch of Eq. 20 follows from it.
field : float
    Norm of a calibrated sample.
path : {"fast", "reference"}
    The reduced 3x3 solver or the 10x10 reference eigen solve of Eq. 21.
dtype : {"float64", "float32"}
    Floating-point type of the C++ computation.

Returns
-------
FitReport

Raises
------
CalibrationError
    When the core reports an error (too few samples, NaN, degenerate
    data, no ellipsoid, bad option).
)doc";

const char* const kFitMethodDoc = R"doc(Any calibration method by name (magcal::fit_method, methods.hpp).

Parameters
----------
samples : array_like, shape (N, 3)
    Raw magnetometer samples, one per row.
method : str
    "minmax", "sphere", "li-griffiths", "als", "ga", "ga-scale-free" or "auto".
settings : GaSettings, optional
    GA options for "ga" and "ga-scale-free"; None: GaSettings.paper().
field : float
    Norm of a calibrated sample.
path : {"fast", "reference"}
    Eq. 21 solver of the GA methods.
quality : {"sampson", "norm_spread"}
    PlaneQuality of "ga-scale-free".
als_noise_sigma : float
    AlsSettings.noise_sigma: known noise std in input units; <= 0 estimates it.
als_max_evaluations : int
    AlsSettings.max_evaluations.
refine : bool
    MethodSettings.refine: refine the result geometrically ("auto" always does).
refine_max_iterations, refine_tolerance, refine_initial_damping
    RefineSettings of the refinement.
refine_distance : {"sampson", "orthogonal", "calibrated"}
    RefineSettings.distance: the residual the refinement minimises
    ("calibrated": the distance in the calibrated frame, maximum likelihood
    for noise in the field). For "auto", "orthogonal" or "calibrated" refines
    every start on it (the default refines on the Sampson distance, polishes
    the chosen fit on the orthogonal one and then chooses the noise frame).
select_noise_frame : bool
    MethodSettings.select_noise_frame: "auto" also fits with the noise in the
    field and keeps it where Vuong's test finds it significantly likelier.
refuse_planar : bool
    MethodSettings.refuse_planar: refuse samples spanning a single plane.
diagnose : bool
    Also run magcal::diagnose and fill verdict, reason and diagnosis (for
    "auto" on the same run of the pipeline: run_auto once, then
    diagnose(X, auto_fit)).
dtype : {"float64", "float32"}
    Floating-point type of the C++ computation.

Returns
-------
FitReport

Raises
------
CalibrationError
    When the core reports an error (including an unknown method).
)doc";

const char* const kCheckNotPlanarDoc = R"doc(The single-plane test of fit_method (magcal::check_not_planar, coverage.hpp).

Conditions the samples and compares the thickness of the cloud off its
plane with the ALS noise estimate (below 3 times: a single plane).

Parameters
----------
samples : array_like, shape (N, 3)
    Raw magnetometer samples, one per row.
dtype : {"float64", "float32"}
    Floating-point type of the C++ computation.

Returns
-------
str or None
    None when the samples pass; otherwise the sentence of the "degenerate"
    CalibrationError that fit_method(refuse_planar=True) raises (exactly
    planar samples, refused already by the conditioning, included).

Raises
------
CalibrationError
    When the samples cannot be conditioned for another reason (too few,
    NaN or infinity).
)doc";

const char* const kFitGaDoc = R"doc(The paper's method: GA with simulated annealing over the plane (magcal::fit_ga).

Parameters
----------
samples : array_like, shape (N, 3)
    Raw magnetometer samples, one per row.
settings : GaSettings
    GA options (GaSettings.paper() is Table 1), including seed and threads.
field : float
    Norm of a calibrated sample.
path : {"fast", "reference"}
    Solver used for the final fit on the best plane.
dtype : {"float64", "float32"}
    Floating-point type of the C++ computation.

Returns
-------
FitReport

Raises
------
CalibrationError
    When the core reports an error.
)doc";

}  // namespace

void define_fit(py::module_& m) {
  py::class_<FitReport>(m, "FitReport", R"doc(What a C++ fit returned (magcal::FitReport), in float64.

magcal.fit() turns it into a Calibration; this class is the raw report.
)doc")
      .def_readonly("G", &FitReport::G, "Upper-triangular 3x3 matrix: calibrated = G (raw - b).")
      .def_readonly("b", &FitReport::b, "Hard-iron offset (3,), in input units.")
      .def_readonly("field", &FitReport::field, "Norm of a calibrated sample.")
      .def_readonly("plane_normal", &FitReport::plane_normal, "(a, b, g) of the plane used (Eq. 18).")
      .def_readonly("lambda_", &FitReport::lambda,
                    "lambda of Eq. 21 in input units ((units)^4): the residual k^T J^T J k.")
      .def_readonly("k", &FitReport::k,
                    "Ellipsoid coefficients [a b c d e f h i j l] (Eq. 12), input units, k^T M k = 1.")
      .def_readonly("n_samples", &FitReport::n_samples, "Number of samples fitted.")
      .def_readonly("norm_mean", &FitReport::norm_mean, "Mean calibrated norm / field.")
      .def_readonly("norm_std", &FitReport::norm_std, "Standard deviation of calibrated norm / field.")
      .def_readonly("norm_spread", &FitReport::norm_spread, "norm_std / norm_mean.")
      .def_readonly("norm_exact", &FitReport::norm_exact,
                    "True when the norm statistics come from the samples (always, from Python).")
      .def_readonly("fitness_history", &FitReport::fitness_history,
                    "Best GA fitness after each generation (Fig. 4); empty for a fixed plane.")
      .def_readonly("ga_evaluations", &FitReport::ga_evaluations, "Fitness evaluations of the GA.")
      .def_readonly("ga_fitness", &FitReport::ga_fitness, "Best GA fitness S (Eq. 22), 0 without GA.")
      .def_readonly("dtype", &FitReport::dtype, "Floating-point type the core computed in.")
      .def_readonly("verdict", &FitReport::verdict,
                    "diagnose()'s verdict: good, poor coverage, degenerate, poor fit; empty if not run.")
      .def_readonly("reason", &FitReport::reason, "diagnose()'s actionable sentence; empty if not run.")
      .def_readonly("diagnosis", &FitReport::diagnosis,
                    "diagnose()'s measurements (flatness, cells_hit, residual_relative, ...); empty if not run.")
      .def_readonly("model", &FitReport::model,
                    "auto only: which calibration the pipeline reported (AutoFit::model): "
                    "refined, li-griffiths (single ellipse), algebraic (unrefined) or sphere; "
                    "empty for the other methods.")
      .def_readonly("polished", &FitReport::polished,
                    "auto only: the refined calibration was polished on the orthogonal distance "
                    "(AutoFit::polished: the starts' Sampson refinements agreed).")
      .def_readonly("noise_frame", &FitReport::noise_frame,
                    "auto only: where the reported refinement puts the noise (AutoFit::noise_frame): "
                    "sensor or field; empty for the other methods and auto's non-refined models.")
      .def_readonly("noise_frame_tested", &FitReport::noise_frame_tested,
                    "auto only: the sensor- and field-noise fits were compared "
                    "(AutoFit::noise_frames.ok); the four values below are 0 otherwise.")
      .def_readonly("sensor_cost", &FitReport::sensor_cost,
                    "NoiseFrameComparison::sensor_cost: the orthogonal fit's sum of squared "
                    "distances, input units^2.")
      .def_readonly("field_cost", &FitReport::field_cost,
                    "NoiseFrameComparison::field_cost: the calibrated-frame fit's comparable cost, "
                    "input units^2.")
      .def_readonly("noise_frame_log_lr", &FitReport::noise_frame_log_lr,
                    "NoiseFrameComparison::log_likelihood_ratio: log L_field - log L_sensor.")
      .def_readonly("noise_frame_z", &FitReport::noise_frame_z,
                    "NoiseFrameComparison::z: Vuong's statistic (field kept above "
                    "AutoSettings::noise_frame_z = 1.96).")
      .def("__repr__", [](const FitReport& r) {
        return py::str("<FitReport n_samples={} norm_spread={!r} dtype={}>")
            .format(r.n_samples, r.norm_spread, r.dtype);
      });

  m.def(
      "fit_plane",
      [](py::handle samples, const Eigen::Vector3d& normal, double field, const std::string& path,
         const std::string& dtype) {
        const bool f32 = parse_float32(dtype);
        const magcal::FitSettings opt = make_options(field, path);
        const Rows rows(samples, "samples");
        return run(rows, f32, [&](const auto& X, auto zero) {
          using S = decltype(zero);
          return fit_plane_rows(X, magcal::Plane<S>(magcal::Vector3<S>(normal.cast<S>())), opt);
        });
      },
      py::arg("samples"), py::arg_v("normal", Eigen::Vector3d(0, 0, 1), "(0.0, 0.0, 1.0)"),
      py::kw_only(), py::arg("field") = 1.0, py::arg("path") = "fast",
      py::arg("dtype") = "float64", kFitPlaneDoc);

  m.def(
      "fit_ga",
      [](py::handle samples, const magcal::GaSettings& settings, double field,
         const std::string& path, const std::string& dtype) {
        const bool f32 = parse_float32(dtype);
        const magcal::FitSettings opt = make_options(field, path);
        const Rows rows(samples, "samples");
        const magcal::GaSettings set = settings;  // a copy the GIL-free call owns
        return run(rows, f32, [&](const auto& X, auto zero) {
          using S = decltype(zero);
          return fit_ga_rows<S>(X, set, opt);
        });
      },
      py::arg("samples"), py::arg("settings"), py::kw_only(), py::arg("field") = 1.0,
      py::arg("path") = "fast", py::arg("dtype") = "float64", kFitGaDoc);

  m.def(
      "check_not_planar",
      [](py::handle samples, const std::string& dtype) -> std::optional<std::string> {
        const bool f32 = parse_float32(dtype);
        const Rows rows(samples, "samples");
        const magcal::Error e = rows.visit([&](const auto& X) {
          py::gil_scoped_release nogil;
          return f32 ? check_not_planar_rows<float>(X) : check_not_planar_rows<double>(X);
        });
        if (!e) return std::nullopt;
        if (e.code != magcal::ErrorCode::degenerate) raise_error(e);
        char text[512];
        magcal::format_error(e, text, sizeof(text));
        return std::string(text);
      },
      py::arg("samples"), py::kw_only(), py::arg("dtype") = "float64", kCheckNotPlanarDoc);

  m.def(
      "fit_reduced_2d",
      [](py::handle samples, double field, const std::string& dtype) {
        const bool f32 = parse_float32(dtype);
        const Rows rows(samples, "samples");
        auto to_dict = [](const auto& c) {
          py::dict d;
          d["origin"] = Eigen::Vector3d(c.origin.template cast<double>());
          d["basis"] = Eigen::Matrix<double, 3, 2>(c.basis.template cast<double>());
          d["normal"] = Eigen::Vector3d(c.normal.template cast<double>());
          d["axis"] = c.axis;
          d["G"] = Eigen::Matrix2d(c.G.template cast<double>());
          d["b"] = Eigen::Vector2d(c.b.template cast<double>());
          d["field"] = static_cast<double>(c.field);
          d["thickness"] = static_cast<double>(c.thickness);
          return d;
        };
        return rows.visit([&](const auto& X) {
          if (f32) {
            auto r = [&] {
              py::gil_scoped_release nogil;
              return fit_reduced_2d_rows<float>(X, field);
            }();
            return to_dict(value_or_raise(r));
          }
          auto r = [&] {
            py::gil_scoped_release nogil;
            return fit_reduced_2d_rows<double>(X, field);
          }();
          return to_dict(value_or_raise(r));
        });
      },
      py::arg("samples"), py::kw_only(), py::arg("field") = 1.0, py::arg("dtype") = "float64",
      R"doc(The reduced 2-D model of single-plane samples (magcal::fit_reduced_2d, reduced2d.hpp).

Returns the fields of magcal::Calibration2D as a dict of float64 arrays and
numbers: origin (3,), basis (3, 2), normal (3,), axis, G (2, 2), b (2,),
field, thickness. magcal.fit_reduced_2d wraps it in a Calibration2D.

Raises
------
CalibrationError
    Too few samples, NaN, samples on a line, no ellipse, a bad field.
)doc");

  const magcal::MethodSettings defaults;
  m.def(
      "fit_method",
      [](py::handle samples, const std::string& method, std::optional<magcal::GaSettings> settings,
         double field, const std::string& path, const std::string& quality,
         double als_noise_sigma, int als_max_evaluations, bool refine, int refine_max_iterations,
         double refine_tolerance, double refine_initial_damping,
         const std::string& refine_distance, bool select_noise_frame, bool refuse_planar,
         bool diagnose, const std::string& dtype) {
        const bool f32 = parse_float32(dtype);
        magcal::Method meth = magcal::Method::automatic;
        if (!magcal::parse_method(method.c_str(), meth))
          raise_error(magcal::make_error(magcal::ErrorCode::invalid_argument,
                                         "unknown method; use minmax, sphere, li-griffiths, als, "
                                         "ga, ga-scale-free or auto"));
        magcal::MethodSettings opt;
        opt.fit = make_options(field, path);
        if (settings) opt.ga = *settings;
        if (quality == "sampson") {
          opt.quality = magcal::PlaneQuality::sampson;
        } else if (quality == "norm_spread") {
          opt.quality = magcal::PlaneQuality::norm_spread;
        } else {
          throw py::value_error("quality must be 'sampson' or 'norm_spread', got '" + quality + "'");
        }
        opt.als.noise_sigma = als_noise_sigma;
        opt.als.max_evaluations = als_max_evaluations;
        opt.refine = refine;
        opt.refinement.max_iterations = refine_max_iterations;
        opt.refinement.tolerance = refine_tolerance;
        opt.refinement.initial_damping = refine_initial_damping;
        if (refine_distance == "sampson") {
          opt.refinement.distance = magcal::RefineDistance::sampson;
        } else if (refine_distance == "orthogonal") {
          opt.refinement.distance = magcal::RefineDistance::orthogonal;
        } else if (refine_distance == "calibrated") {
          opt.refinement.distance = magcal::RefineDistance::calibrated;
        } else {
          throw py::value_error(
              "refine_distance must be 'sampson', 'orthogonal' or 'calibrated', got '" +
              refine_distance + "'");
        }
        opt.select_noise_frame = select_noise_frame;
        opt.refuse_planar = refuse_planar;
        const Rows rows(samples, "samples");
        return rows.visit([&](const auto& X) {
          if (f32) {
            auto r = [&] {
              py::gil_scoped_release nogil;
              return fit_method_rows<float>(X, meth, opt, diagnose);
            }();
            return to_python(value_or_raise(r));
          }
          auto r = [&] {
            py::gil_scoped_release nogil;
            return fit_method_rows<double>(X, meth, opt, diagnose);
          }();
          return to_python(value_or_raise(r));
        });
      },
      py::arg("samples"), py::arg("method"), py::kw_only(), py::arg("settings") = py::none(),
      py::arg("field") = defaults.fit.field, py::arg("path") = "fast",
      py::arg("quality") = "sampson", py::arg("als_noise_sigma") = defaults.als.noise_sigma,
      py::arg("als_max_evaluations") = defaults.als.max_evaluations,
      py::arg("refine") = defaults.refine,
      py::arg("refine_max_iterations") = defaults.refinement.max_iterations,
      py::arg("refine_tolerance") = defaults.refinement.tolerance,
      py::arg("refine_initial_damping") = defaults.refinement.initial_damping,
      py::arg("refine_distance") = "sampson",
      py::arg("select_noise_frame") = defaults.select_noise_frame,
      py::arg("refuse_planar") = defaults.refuse_planar, py::arg("diagnose") = false,
      py::arg("dtype") = "float64", kFitMethodDoc);
}

}  // namespace magcal_py
