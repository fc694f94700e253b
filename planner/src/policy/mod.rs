//! Policy sets: build, binary file format, cache, and the online queries the global layer and agent use.
