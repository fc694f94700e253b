//! The global open-loop layer: the time-dependent implicit graph, successors, edge weights, heuristic and implicit A*.
//!
//! [`Graph`] holds every car waypoint seen so far as a vertex whose time stamp is its current ETA,
//! updated every epoch; no edge is ever stored. [`Planner::plan`] runs implicit A* from a source
//! vertex to the goal, generating edges at expansion time ([`search`]), pricing them with an
//! [`EdgeWeights`] (HHP's negative value functions in [`hhp`], or the nominal weights of the RHC
//! baseline) and returns the path cut into [`MacroAction`]s.
//!
//! ```
//! use dreamr_planner::feed::{CarInfo, Epoch, Waypoint};
//! use dreamr_planner::global::{Graph, MacroKind, NominalWeights, Planner, SearchConfig};
//! use dreamr_planner::params::Params;
//! // One slow car driving east from x = 1 km to the goal at x = 4 km.
//! let route = (1..=4).map(|i| Waypoint { id: i, pos: [1000.0 * i as f64, 0.0], eta: 150.0 * i as f64 }).collect();
//! let epoch = Epoch { index: 0, time: 0.0, cars: vec![CarInfo { id: "car-1".into(), pos: [0.0, 0.0], route: Some(route), track: vec![] }] };
//! let mut graph = Graph::new([4000.0, 0.0]);
//! graph.update(&epoch);
//! let source = graph.add_drone_vertex([0.0, 0.0], 0.0);
//! let p = Params::paper();
//! let mut planner = Planner::default();
//! // Energy only: ride.
//! let plan = planner.plan(&graph, source, [0.0, 0.0], &NominalWeights::new(&p, 1.0), &SearchConfig::new(&p, 1.0)).unwrap();
//! let kinds: Vec<_> = plan.macros.iter().map(|m| m.kind).collect();
//! assert_eq!(kinds, [MacroKind::ConstrainedFlight, MacroKind::Ride, MacroKind::UnconstrainedFlight]);
//! // Time only: fly straight to the goal.
//! let plan = planner.plan(&graph, source, [0.0, 0.0], &NominalWeights::new(&p, 0.0), &SearchConfig::new(&p, 0.0)).unwrap();
//! assert_eq!(plan.macros.len(), 1);
//! ```

pub mod astar;
pub mod graph;
pub mod hhp;
mod index;
mod relaxed;
pub mod search;
pub mod weights;

pub use graph::{CarIdx, CarRoute, Graph, VertexId};
pub use hhp::{HhpBounds, HhpWeights};
pub use index::DEFAULT_CELL_SIDE;
pub use search::{MacroAction, MacroKind, Plan, Planner, decompose};
pub use weights::{EdgeWeights, Feasibility, NominalWeights, SearchConfig};
