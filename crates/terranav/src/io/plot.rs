//! PNG line charts (plotters, bitmap backend, no system fonts needed).
