//! Planner parameters: one serde/TOML config with the paper's values in SI units, and the fidelity switch.
