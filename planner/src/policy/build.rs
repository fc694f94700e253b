//! Solving policy sets (all betas of one alpha together) and the on-disk cache.

use super::{BuildStats, PolicyError, PolicySet, Progress, Stage, check_weight};
use crate::dynamics::{DroneModel, controls};
use crate::grid::drone_grid;
use crate::mdp::cf::{self, CfSpec, MAX_BETAS};
use crate::mdp::ride::RideValues;
use crate::mdp::transitions::Transitions;
use crate::mdp::uf::{self, UfSpec};
use crate::params::Params;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Shares of the progress bar per stage.
const SAMPLING: f64 = 0.1;
const CF: f64 = 0.7;
const UF: f64 = 0.15;

impl PolicySet {
    /// Solves the set for one (params, alpha, beta) without touching any file.
    pub fn build(
        params: &Params,
        alpha: f64,
        beta: f64,
        progress: &dyn Fn(Progress),
    ) -> Result<PolicySet, PolicyError> {
        let mut sets = Self::build_many(params, alpha, &[beta], progress)?;
        // build_many returns one set per requested beta.
        Ok(sets.swap_remove(0))
    }

    /// Solves the sets of several betas for one alpha, sharing the transition table, the
    /// pre-abort, out-of-horizon and UF solves. Returns one set per beta, in order.
    pub fn build_many(
        params: &Params,
        alpha: f64,
        betas: &[f64],
        progress: &dyn Fn(Progress),
    ) -> Result<Vec<PolicySet>, PolicyError> {
        params.validate()?;
        check_weight("alpha", alpha)?;
        for &b in betas {
            check_weight("beta", b)?;
        }
        let start = Instant::now();
        let grid = drone_grid(params);
        let model = DroneModel::new(params);
        let ctrl = controls(params);
        let report = |stage: Stage, done: usize, total: usize, base: f64, share: f64| {
            let overall = base + share * done as f64 / total.max(1) as f64;
            progress(Progress {
                stage,
                done,
                total,
                overall,
            });
        };
        let table = Transitions::build(
            &grid,
            &model,
            &ctrl,
            params.mc_samples,
            params.seed,
            &|d, t| report(Stage::Sampling, d, t, 0.0, SAMPLING),
        );
        let sampling_seconds = start.elapsed().as_secs_f64();
        let time_cost = model.step_time_cost();
        let phi = failure_penalty(params, &model, &table, alpha);
        // Both fidelities re-solve beta with the finite phi: v0.2's policy files (the names its
        // solver loads, `...-poly-abort_thresh-0.75.jld`) come from its combined script, which
        // keeps phi; only HEAD's separate beta script ran with phi = infinity (bug 14.2).
        let phi_beta = phi;
        let chunks: Vec<&[f64]> = betas.chunks(MAX_BETAS).collect();
        let passes = chunks.len().max(1);
        let mut solutions = Vec::new();
        for (pass, chunk) in chunks.iter().enumerate() {
            let spec = CfSpec {
                alpha,
                out_of_horizon_alpha: params.out_of_horizon_alpha(alpha),
                time_cost,
                horizon: params.horizon,
                phi,
                phi_beta,
                betas: chunk.to_vec(),
            };
            let base = SAMPLING + CF * pass as f64 / passes as f64;
            solutions.push(cf::solve(&table, &spec, &|d, t| {
                report(Stage::ConstrainedFlight, d, t, base, CF / passes as f64)
            }));
        }
        let cf_seconds = start.elapsed().as_secs_f64() - sampling_seconds;
        let uf_spec = UfSpec {
            alpha,
            time_cost,
            reach_bonus: if params.fidelity == crate::params::Fidelity::DreamrV02 {
                params.flight_reach_reward
            } else {
                0.0
            },
            tolerance: params.uf_tolerance,
            max_sweeps: if params.lavi_uf() {
                uf::LAVI_V02_SWEEPS
            } else {
                params.uf_max_sweeps
            },
            lavi: params.lavi_uf(),
        };
        let ufs = uf::solve(&grid, &model, &table, &uf_spec, &|d, t| {
            report(Stage::UnconstrainedFlight, d, t, SAMPLING + CF, UF)
        });
        if ufs.residual >= params.uf_tolerance && !params.lavi_uf() {
            tracing::warn!(
                sweeps = ufs.sweeps,
                residual = ufs.residual,
                "UF value iteration stopped at the sweep cap"
            );
        }
        let uf_seconds = start.elapsed().as_secs_f64() - sampling_seconds - cf_seconds;
        let ride = RideValues::solve(params.horizon, time_cost, params.no_hopoff_penalty);
        let stats = BuildStats {
            uf_sweeps: ufs.sweeps,
            uf_residual: ufs.residual,
            table_entries: table.num_entries(),
            seconds: start.elapsed().as_secs_f64(),
            sampling_seconds,
            cf_seconds,
            uf_seconds,
        };
        let mut sets = Vec::with_capacity(betas.len());
        for (chunk, sol) in chunks.iter().zip(solutions) {
            for (j, &beta) in chunk.iter().enumerate() {
                sets.push(PolicySet {
                    params: params.clone(),
                    alpha,
                    beta,
                    grid: grid.clone(),
                    model,
                    controls: ctrl.clone(),
                    n: grid.num_vertices(),
                    cf_by_vertex: super::transpose(&sol.beta[j], grid.num_vertices()),
                    cf: sol.beta[j].clone(),
                    pre: sol.pre.clone(),
                    out_of_horizon: sol.out_of_horizon.clone(),
                    uf: ufs.values.clone(),
                    worst: sol.worst.clone(),
                    phi,
                    phi_beta,
                    ride: ride.clone(),
                    stats,
                });
            }
        }
        Ok(sets)
    }

    /// Assembles a set from stored values (the file reader).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn from_parts(
        params: &Params,
        alpha: f64,
        beta: f64,
        values: StoredValues,
    ) -> PolicySet {
        let grid = drone_grid(params);
        let model = DroneModel::new(params);
        let n = grid.num_vertices();
        PolicySet {
            params: params.clone(),
            alpha,
            beta,
            n,
            grid,
            model,
            controls: controls(params),
            cf_by_vertex: super::transpose(&values.cf, n),
            cf: values.cf,
            pre: values.pre,
            out_of_horizon: values.out_of_horizon,
            uf: values.uf,
            worst: values.worst,
            phi: values.phi,
            phi_beta: values.phi_beta,
            ride: RideValues::solve(
                params.horizon,
                model.step_time_cost(),
                params.no_hopoff_penalty,
            ),
            stats: BuildStats {
                uf_sweeps: values.uf_sweeps,
                uf_residual: values.uf_residual,
                ..BuildStats::default()
            },
        }
    }
}

/// The solved arrays as stored in a file.
#[derive(Debug)]
pub(super) struct StoredValues {
    pub cf: Vec<f32>,
    pub pre: Vec<f32>,
    pub out_of_horizon: Vec<f32>,
    pub uf: Vec<f32>,
    pub worst: Vec<f64>,
    pub phi: f64,
    pub phi_beta: f64,
    pub uf_sweeps: usize,
    pub uf_residual: f64,
}

/// The failure penalty phi (paper eq. 8).
///
/// v0.2: K x the largest mean sampled step cost over all (vertex, control), the authors'
/// one-pass procedure (section 4.3). Corrected: K x a deterministic upper bound of
/// any step cost, alpha E_max + (1 - alpha) T, which bounds the difference of any two K-step
/// control costs as the paper asks, is positive even at alpha = 0 and does not depend on the
/// seed.
fn failure_penalty(params: &Params, model: &DroneModel, table: &Transitions, alpha: f64) -> f64 {
    let k = params.horizon as f64;
    let time = (1.0 - alpha) * model.step_time_cost();
    if params.fidelity == crate::params::Fidelity::DreamrV02 {
        let max_energy = table.energies().iter().fold(0.0f32, |m, &e| m.max(e));
        k * (alpha * f64::from(max_energy) + time)
    } else {
        k * (alpha * model.max_step_energy() + time)
    }
}

/// What a [`PolicyCache`] holds for one (params, alpha, beta).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Cached {
    /// No file.
    Missing,
    /// A file that cannot be used (truncated, corrupted, solved for something else): why.
    Damaged(String),
    /// A whole file of the right set.
    Valid,
}

/// A directory of policy files, one per (parameter hash, alpha, beta).
#[derive(Debug, Clone)]
pub struct PolicyCache {
    dir: PathBuf,
}

impl PolicyCache {
    /// A cache in `dir` (created on first write).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        PolicyCache { dir: dir.into() }
    }

    /// The cache directory the environment names: `DREAMR_POLICY_CACHE`, else
    /// `$DREAMR_CACHE_DIR/policies` (the CLI's cache), else `fallback`.
    pub fn dir_from_env(fallback: impl Into<PathBuf>) -> PathBuf {
        std::env::var_os("DREAMR_POLICY_CACHE")
            .map(PathBuf::from)
            .or_else(|| {
                std::env::var_os("DREAMR_CACHE_DIR").map(|d| PathBuf::from(d).join("policies"))
            })
            .unwrap_or_else(|| fallback.into())
    }

    /// The cache directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file of one (params, alpha, beta).
    pub fn path(&self, params: &Params, alpha: f64, beta: f64) -> PathBuf {
        let hash = params.solver_hash_hex();
        self.dir.join(format!(
            "policy-{}-alpha{alpha:.4}-beta{beta:.4}.dpol",
            &hash[..16]
        ))
    }

    /// Whether the set of (params, alpha, beta) is cached and whole (checked as [`PolicySet::load`]
    /// checks it: the checksum over every byte, the parameters, alpha and beta).
    pub fn contains(&self, params: &Params, alpha: f64, beta: f64) -> bool {
        self.check(params, alpha, beta) == Cached::Valid
    }

    /// What the cache holds for (params, alpha, beta), every byte of the file checked.
    pub fn check(&self, params: &Params, alpha: f64, beta: f64) -> Cached {
        let path = self.path(params, alpha, beta);
        if !path.exists() {
            return Cached::Missing;
        }
        match PolicySet::verify_file(&path, params, alpha, beta) {
            Ok(()) => Cached::Valid,
            Err(e) => Cached::Damaged(e.to_string()),
        }
    }

    /// The cached set, or `None` when it is missing or damaged (with a warning saying so; the
    /// next [`PolicyCache::get`] solves it again).
    pub fn load_cached(&self, params: &Params, alpha: f64, beta: f64) -> Option<PolicySet> {
        let path = self.path(params, alpha, beta);
        if !path.exists() {
            return None;
        }
        match PolicySet::load(&path, params, alpha, beta) {
            Ok(set) => Some(set),
            Err(e) => {
                tracing::warn!("{}; solving it again", super::chain(&e));
                None
            }
        }
    }

    /// Loads the set, or solves it (with all of `params.betas` that are missing) and stores it.
    /// A cached file that cannot be read is solved again and replaced.
    pub fn get(
        &self,
        params: &Params,
        alpha: f64,
        beta: f64,
        progress: &dyn Fn(Progress),
    ) -> Result<PolicySet, PolicyError> {
        check_weight("alpha", alpha)?;
        check_weight("beta", beta)?;
        if let Some(set) = self.load_cached(params, alpha, beta) {
            return Ok(set);
        }
        let mut betas = vec![beta];
        betas.extend(
            params
                .betas
                .iter()
                .filter(|&&b| b != beta && !self.contains(params, alpha, b)),
        );
        let sets = self.build_and_store(params, alpha, &betas, progress)?;
        Ok(sets.into_iter().next().expect("one set per beta"))
    }

    /// Solves the given betas for one alpha and stores them all; returns the sets in order.
    pub fn build_and_store(
        &self,
        params: &Params,
        alpha: f64,
        betas: &[f64],
        progress: &dyn Fn(Progress),
    ) -> Result<Vec<PolicySet>, PolicyError> {
        let sets = PolicySet::build_many(params, alpha, betas, progress)?;
        std::fs::create_dir_all(&self.dir).map_err(|source| PolicyError::Io {
            path: self.dir.clone(),
            source,
        })?;
        for (i, set) in sets.iter().enumerate() {
            set.save(&self.path(params, alpha, set.beta()))?;
            let overall = SAMPLING
                + CF
                + UF
                + (1.0 - SAMPLING - CF - UF) * (i + 1) as f64 / sets.len() as f64;
            progress(Progress {
                stage: Stage::Saving,
                done: i + 1,
                total: sets.len(),
                overall,
            });
        }
        Ok(sets)
    }
}
