// magcal Python bindings: lambda of Eq. 21 for many planes in one call
// (magcal::PlaneSolver, or the 10x10 reference solve).
#include <pybind11/stl.h>

#include <string>
#include <vector>

#include "bindings.hpp"

namespace magcal_py {

void define_plane(py::module_& m) {
  m.def(
      "plane_lambda",
      [](py::handle samples, py::handle normals, const std::string& path,
         const std::string& dtype) {
        const bool f32 = parse_float32(dtype);
        if (path != "fast" && path != "reference")
          throw py::value_error("path must be 'fast' or 'reference', got '" + path + "'");
        const bool reference = path == "reference";
        const Rows rows(samples, "samples");
        const Rows planes(normals, "normals", "M", /*float64_only=*/true);
        py::array_t<double> out(static_cast<py::ssize_t>(planes.size()));
        double* dst = out.mutable_data();
        const RowsMap<double> P = planes.map<double>();
        const magcal::Error err = rows.visit([&](const auto& X) {
          py::gil_scoped_release nogil;
          return f32 ? plane_lambda_rows<float>(X, P, reference, dst)
                     : plane_lambda_rows<double>(X, P, reference, dst);
        });
        if (err) raise_error(err);
        return out;
      },
      py::arg("samples"), py::arg("normals"), py::kw_only(), py::arg("path") = "fast",
      py::arg("dtype") = "float64",
      R"doc(lambda of Eq. 21 for each plane, in the units of the samples.

For every row (a, b, g) of ``normals`` (Eq. 18) this is the positive
eigenvalue of J^T J k = lambda M k (Eq. 21), with M built for the branch
that Eq. 20 picks (the coordinate with the largest |coefficient| is
eliminated). The samples are conditioned once, then all planes are solved
in C++ without the GIL.

Parameters
----------
samples : array_like, shape (N, 3)
    Raw magnetometer samples.
normals : array_like, shape (M, 3)
    Plane coefficients (a, b, g), one plane per row.
path : {"fast", "reference"}
    The reduced 3x3 solver or the 10x10 reference eigen solve.
dtype : {"float64", "float32"}
    Floating-point type of the C++ computation.

Returns
-------
numpy.ndarray, shape (M,)
    lambda in (units of samples)^4; NaN for a zero or non-finite normal,
    or a plane with no positive eigenvalue.

Raises
------
CalibrationError
    When the samples cannot be fitted at all (too few, NaN, degenerate).
)doc");

  // Benchmark hook, not API: bench/python_throughput.py compares
  // magcal.plane_lambda with the same batched kernel timed inside C++.
  m.def(
      "_bench_plane_lambda",
      [](py::handle samples, py::handle normals, int repeats, const std::string& dtype) {
        const bool f32 = parse_float32(dtype);
        if (repeats < 1) throw py::value_error("repeats must be >= 1");
        const Rows rows(samples, "samples", "N", /*float64_only=*/true);
        const Rows planes(normals, "normals", "M", /*float64_only=*/true);
        std::vector<double> seconds(static_cast<std::size_t>(repeats));
        const RowsMap<double> X = rows.map<double>();
        const RowsMap<double> P = planes.map<double>();
        magcal::Error err;
        {
          py::gil_scoped_release nogil;
          err = f32 ? bench_lambda_batch_rows<float>(X, P, repeats, seconds.data())
                    : bench_lambda_batch_rows<double>(X, P, repeats, seconds.data());
        }
        if (err) raise_error(err);
        return seconds;
      },
      py::arg("samples"), py::arg("normals"), py::kw_only(), py::arg("repeats") = 5,
      py::arg("dtype") = "float64",
      R"doc(Benchmark hook: seconds per call of the C++ batched kernel.

Conditions ``samples`` and builds the plane solver once, copies ``normals``
into a packed C++ array, then times ``repeats`` calls of
PlaneSolver::lambda_batch over all normals with std::chrono::steady_clock,
without the GIL and without any Python in the timed region. This is the
C++ baseline that ``magcal.plane_lambda`` (same kernel, same compiler
flags, plus the array hand-over and the conversion to input units) is
compared with in bench/python_throughput.py. Not part of the API.

Returns
-------
list of float
    Wall-clock seconds of each call.
)doc");
}

}  // namespace magcal_py
