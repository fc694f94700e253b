//! The methods a sweep compares: HHP at each beta, the RHC baseline and the direct flight.
//! [`MethodName::spec`] is the one place that says what a method is; every other part of the
//! sweep (agents, seeds, policy sets, order, labels, styles) reads it from there.

use clap::ValueEnum;
use dreamr_planner::agent::AgentKind;

/// A method as named on the command line (`--methods hhp,direct`). The order of the variants
/// is the canonical order of results, tables and figures.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum MethodName {
    /// Hierarchical hybrid planning, once per beta (`--betas`).
    Hhp,
    /// The receding-horizon control baseline (paper section V-A).
    Rhc,
    /// Fly straight to the goal with the unconstrained-flight policy.
    Direct,
}

/// What a method is, for every part of the sweep.
#[derive(Debug, Clone, Copy)]
pub struct MethodSpec {
    /// Its name in results and on the command line.
    pub name: &'static str,
    /// Run once per beta of the sweep (HHP), or once (beta not used).
    pub per_beta: bool,
    /// The agent that runs it.
    pub agent: AgentKind,
    /// Its label in figures and tables (the beta is appended for per-beta methods).
    pub label: &'static str,
    /// A fixed palette index for its figures, or `None` for the next free one.
    pub style: Option<usize>,
}

impl MethodName {
    /// The one dispatch point: a new method is one arm here and a variant above.
    pub fn spec(self) -> MethodSpec {
        match self {
            MethodName::Hhp => MethodSpec {
                name: "hhp",
                per_beta: true,
                agent: AgentKind::Hhp,
                label: "HHP",
                style: None,
            },
            MethodName::Rhc => MethodSpec {
                name: "rhc",
                per_beta: false,
                agent: AgentKind::Rhc,
                label: "RHC",
                style: Some(crate::plot::VERMILLION),
            },
            MethodName::Direct => MethodSpec {
                name: "direct",
                per_beta: false,
                agent: AgentKind::Direct,
                label: "direct flight",
                style: Some(crate::plot::BLACK),
            },
        }
    }
}

/// One method of a sweep: a name and, for per-beta methods, its beta.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Method {
    /// The method.
    pub method: MethodName,
    /// Its beta (`None` for a method that does not use one).
    pub beta: Option<f64>,
}

impl Method {
    /// The methods of `names` with every beta of `betas` for the per-beta ones, in canonical
    /// order, without repeats.
    pub fn expand(names: &[MethodName], betas: &[f64]) -> Vec<Method> {
        let mut names = names.to_vec();
        names.sort();
        names.dedup();
        let mut betas = betas.to_vec();
        betas.sort_by(f64::total_cmp);
        betas.dedup();
        let mut out = Vec::new();
        for name in names {
            if name.spec().per_beta {
                out.extend(betas.iter().map(|&b| Method {
                    method: name,
                    beta: Some(b),
                }));
            } else {
                out.push(Method {
                    method: name,
                    beta: None,
                });
            }
        }
        out
    }

    /// The canonical order: by name (the enum's order), then beta.
    pub fn cmp_canonical(&self, other: &Method) -> std::cmp::Ordering {
        self.method.cmp(&other.method).then_with(|| {
            let b = |m: &Method| m.beta.unwrap_or(f64::NEG_INFINITY);
            b(self).total_cmp(&b(other))
        })
    }

    /// A stable text key: `hhp-0.35`, `direct` (seed derivation, file names).
    pub fn key(&self) -> String {
        match self.beta {
            Some(b) => format!("{}-{b}", self.method.spec().name),
            None => self.method.spec().name.to_owned(),
        }
    }

    /// Its label in figures and tables: `HHP, β = 0.35`, `direct flight`.
    pub fn label(&self) -> String {
        let spec = self.method.spec();
        match self.beta {
            Some(b) => format!("{}, β = {b}", spec.label),
            None => spec.label.to_owned(),
        }
    }

    /// The beta of the policy set the method flies with: its own, or `fallback` (a method
    /// without a beta only uses the parts of a set that every beta shares: the flight to the
    /// goal, or for RHC the set's parameters and alpha).
    pub fn policy_beta(&self, fallback: f64) -> f64 {
        self.beta.unwrap_or(fallback)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expand_gives_every_beta_of_hhp_in_canonical_order() {
        let m = Method::expand(
            &[
                MethodName::Direct,
                MethodName::Hhp,
                MethodName::Rhc,
                MethodName::Hhp,
            ],
            &[0.95, 0.35, 0.35],
        );
        let keys: Vec<String> = m.iter().map(Method::key).collect();
        assert_eq!(keys, ["hhp-0.35", "hhp-0.95", "rhc", "direct"]);
        assert_eq!(m[0].label(), "HHP, β = 0.35");
        assert_eq!(m[2].label(), "RHC");
        assert_eq!(m[3].label(), "direct flight");
        assert_eq!(m[3].policy_beta(0.55), 0.55);
        assert_eq!(m[1].policy_beta(0.55), 0.95);
    }
}
