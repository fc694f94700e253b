//! Integration tests against a real SUMO: one binary, one module per area.
