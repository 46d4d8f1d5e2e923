// magcal Python bindings: magcal::GaSettings.
#include "bindings.hpp"
#include "magcal/paper/ga.hpp"

namespace magcal_py {

void define_settings(py::module_& m) {
  using magcal::GaSettings;
  py::class_<GaSettings>(m, "GaSettings", R"doc(Options of the genetic plane search (C++ magcal::GaSettings).

The defaults are the paper's Table 1 where it gives a value (400
generations of 600 individuals, crossover 0.85, initial mutation 0.2,
initial temperature 50); the operators it leaves open are magcal's
choices. ``GaSettings()`` equals ``GaSettings.paper()``.
)doc")
      .def(py::init<>(), "Table 1 settings (the same as GaSettings.paper()).")
      .def_static("paper", &GaSettings::paper, "Table 1 exactly: 400 generations of 600 individuals.")
      .def_static("fast", &GaSettings::fast,
                  "A lighter search (60 generations of 80) that reaches the same plane on tumble data.")
      .def_readwrite("generations", &GaSettings::generations, "Number of generations (Table 1: 400).")
      .def_readwrite("population", &GaSettings::population, "Population size (Table 1: 600).")
      .def_readwrite("crossover", &GaSettings::crossover, "Crossover probability (Table 1: 0.85).")
      .def_readwrite("mutation", &GaSettings::mutation,
                     "Initial mutation probability per gene (Table 1: 0.2).")
      .def_readwrite("temperature", &GaSettings::temperature,
                     "Initial simulated-annealing temperature T (Table 1: 50), in units of the "
                     "median fitness of generation 0.")
      .def_readwrite("final_temperature_ratio", &GaSettings::final_temperature_ratio,
                     "Geometric cooling: the last generation runs at temperature * this ratio.")
      .def_readwrite("final_mutation_ratio", &GaSettings::final_mutation_ratio,
                     "The mutation probability decays linearly to mutation * this ratio.")
      .def_readwrite("mutation_sigma", &GaSettings::mutation_sigma,
                     "Initial Gaussian mutation step (genes lie in [-1, 1]).")
      .def_readwrite("mutation_sigma_final", &GaSettings::mutation_sigma_final,
                     "Final Gaussian mutation step (geometric decay from mutation_sigma).")
      .def_readwrite("tournament", &GaSettings::tournament, "Tournament size for parent selection.")
      .def_readwrite("seed", &GaSettings::seed, "Seed of the random streams (results depend only on it).")
      .def_readwrite("threads", &GaSettings::threads,
                     "Threads for the population: 0 all available (OpenMP), 1 serial. The result "
                     "does not depend on it.")
      .def(
          "validate",
          [](const GaSettings& s) {
            if (const magcal::Error e = s.validate()) raise_error(e);
          },
          "Raises CalibrationError (code 'invalid_argument') when an option is out of range.")
      .def("__repr__", [](const GaSettings& s) {
        return py::str(
                   "GaSettings(generations={!r}, population={!r}, crossover={!r}, mutation={!r}, "
                   "temperature={!r}, final_temperature_ratio={!r}, final_mutation_ratio={!r}, "
                   "mutation_sigma={!r}, mutation_sigma_final={!r}, tournament={!r}, seed={!r}, "
                   "threads={!r})")
            .format(s.generations, s.population, s.crossover, s.mutation, s.temperature,
                    s.final_temperature_ratio, s.final_mutation_ratio, s.mutation_sigma,
                    s.mutation_sigma_final, s.tournament, s.seed, s.threads);
      });
}

}  // namespace magcal_py
