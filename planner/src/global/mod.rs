//! The global open-loop layer: the time-dependent implicit graph, successors, edge weights, heuristic and implicit A*.
