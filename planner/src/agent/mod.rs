//! Agents: the HHP agent (Algorithm 1) and the direct-flight baseline.
