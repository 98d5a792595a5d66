# Benchmarks: built with the project, never run by ctest. See docs/benchmarks.md.
