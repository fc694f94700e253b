//! The episode simulator: drone dynamics, BOARD / ALIGHT / STAY, costs, success and failure, trace and metrics.
