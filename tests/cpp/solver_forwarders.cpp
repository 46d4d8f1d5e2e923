// Out-of-line forwarders of test_util.hpp for the PlaneSolver / PaperFitness
// members that go through the vectorised plane kernel (GCC inlines, and so
// recompiles, in-class members despite magcal::instances' extern template
// declarations): the kernel is compiled here once for the whole suite.
#include "test_util.hpp"

namespace magcal_test {
double solver_lambda(const magcal::PlaneSolver<double>& s, const Eigen::Vector3d& normal) {
  return s.lambda(normal);
}
bool solver_admissible(const magcal::PlaneSolver<double>& s, const Eigen::Vector3d& normal) {
  return s.admissible(normal);
}
void solver_lambda_batch(const magcal::PlaneSolver<double>& s, const Eigen::Vector3d* normals,
                         double* out, int count, bool* valid) {
  s.lambda_batch(normals, out, count, valid);
}
magcal::Result<magcal::PlaneSolution<double>> solver_solve(const magcal::PlaneSolver<double>& s,
                                                           const magcal::Plane<double>& plane) {
  return s.solve(plane);
}
double paper_fitness(const magcal::PaperFitness<double>& f, const Eigen::Vector3d& genes) {
  return f(genes);
}
void paper_fitness_batch(const magcal::PaperFitness<double>& f, const Eigen::Vector3d* genes,
                         double* out, int n) {
  f.evaluate(genes, out, n);
}
}  // namespace magcal_test
