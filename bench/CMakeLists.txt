# Benchmarks print their figures (CSV + a table); they are not tests.
