//! The compact binary policy file.
//!
//! Layout, all little-endian:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `DREAMRPS` |
//! | 4 | format version (u32, [`FORMAT_VERSION`]) |
//! | 64 | solver parameter hash, ASCII hex ([`Params::solver_hash_hex`]) |
//! | 8 + 8 | alpha, beta (f64) |
//! | 8 + 8 | phi, phi_beta (f64, phi_beta may be +inf) |
//! | 4 + 4 | N vertices, K (u32) |
//! | 4 + 8 | UF sweeps (u32), UF residual (f64) |
//! | 8 (K+1) | worst(h) (f64) |
//! | 4 (K+1) N | V^beta_h (f32), then V^pre_h likewise |
//! | 4 N + 4 N | V^nt_K, V_UF (f32) |
//! | 4 + L | the parameters as TOML (u32 length, UTF-8), informative |
//! | 32 | SHA-256 of everything before it |
//!
//! The full-size file is about 24 MB; values are f32 (7 significant digits, far below the
//! Monte-Carlo error of the solve).

use super::build::StoredValues;
use super::{FORMAT_VERSION, PolicyError, PolicySet};
use crate::params::Params;
use sha2::{Digest, Sha256};
use std::path::Path;

const MAGIC: &[u8; 8] = b"DREAMRPS";

impl PolicySet {
    /// Writes the set to `path` (atomically: a temporary file renamed into place).
    pub fn save(&self, path: &Path) -> Result<(), PolicyError> {
        let bytes = self.to_bytes();
        let io = |source| PolicyError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        std::fs::write(&tmp, &bytes).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Reads a set and checks that it was solved for `params` (solver hash), `alpha` and `beta`.
    pub fn load(
        path: &Path,
        params: &Params,
        alpha: f64,
        beta: f64,
    ) -> Result<PolicySet, PolicyError> {
        let file = read_checked(path, params, alpha, beta)?;
        Ok(PolicySet::from_parts(params, alpha, beta, file.values))
    }

    /// Checks the file at `path` as [`PolicySet::load`] does (the checksum over every byte,
    /// the version, parameters, alpha, beta and sizes) without assembling the set.
    pub fn verify_file(
        path: &Path,
        params: &Params,
        alpha: f64,
        beta: f64,
    ) -> Result<(), PolicyError> {
        read_checked(path, params, alpha, beta).map(|_| ())
    }
}

fn read_checked(
    path: &Path,
    params: &Params,
    alpha: f64,
    beta: f64,
) -> Result<FileContents, PolicyError> {
    params.validate()?;
    let bytes = std::fs::read(path).map_err(|source| PolicyError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file = parse(&bytes).map_err(|reason| PolicyError::Format {
        path: path.to_path_buf(),
        reason,
    })?;
    let want_hash = params.solver_hash_hex();
    if file.hash != want_hash {
        return Err(PolicyError::Mismatch {
            path: path.to_path_buf(),
            found: format!("parameters with hash {}", &file.hash[..16]),
            expected: format!("hash {} (other parameters)", &want_hash[..16]),
        });
    }
    if file.alpha != alpha || file.beta != beta {
        return Err(PolicyError::Mismatch {
            path: path.to_path_buf(),
            found: format!("alpha {} beta {}", file.alpha, file.beta),
            expected: format!("alpha {alpha} beta {beta}"),
        });
    }
    let grid_n = params.xy_points.pow(2) * params.vel_points.pow(2);
    if file.n != grid_n || file.k != params.horizon {
        return Err(PolicyError::Format {
            path: path.to_path_buf(),
            reason: format!(
                "sizes N {} K {} do not match the parameters (N {grid_n} K {})",
                file.n, file.k, params.horizon
            ),
        });
    }
    Ok(file)
}

impl PolicySet {
    /// The file bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.n;
        let k = self.params.horizon;
        let toml = self.params.to_toml_string();
        let mut b = Vec::with_capacity(200 + 8 * (k + 1) + 8 * (k + 1) * n + 8 * n + toml.len());
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        b.extend_from_slice(self.params.solver_hash_hex().as_bytes());
        for x in [self.alpha, self.beta, self.phi, self.phi_beta] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        for x in [n as u32, k as u32, self.stats.uf_sweeps as u32] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b.extend_from_slice(&self.stats.uf_residual.to_le_bytes());
        self.worst
            .iter()
            .for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        for arr in [&self.cf, &self.pre, &self.out_of_horizon, &self.uf] {
            arr.iter()
                .for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        }
        b.extend_from_slice(&(toml.len() as u32).to_le_bytes());
        b.extend_from_slice(toml.as_bytes());
        let digest = Sha256::digest(&b);
        b.extend_from_slice(&digest);
        b
    }
}

struct FileContents {
    hash: String,
    alpha: f64,
    beta: f64,
    n: usize,
    k: usize,
    values: StoredValues,
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, len: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(len).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| format!("truncated while reading {what}"))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn arr<const L: usize>(&mut self, what: &str) -> Result<[u8; L], String> {
        let s = self.take(L, what)?;
        let mut a = [0u8; L];
        a.copy_from_slice(s);
        Ok(a)
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.arr(what)?))
    }

    fn f64(&mut self, what: &str) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.arr(what)?))
    }

    fn f64s(&mut self, count: usize, what: &str) -> Result<Vec<f64>, String> {
        let s = self.take(count.checked_mul(8).ok_or("size overflow")?, what)?;
        Ok(s.chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect())
    }

    fn f32s(&mut self, count: usize, what: &str) -> Result<Vec<f32>, String> {
        let s = self.take(count.checked_mul(4).ok_or("size overflow")?, what)?;
        Ok(s.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

fn parse(bytes: &[u8]) -> Result<FileContents, String> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not a dreamr policy file (bad magic)".into());
    }
    if bytes.len() < MAGIC.len() + 4 + 32 {
        return Err("truncated header".into());
    }
    let mut r = Reader {
        bytes,
        at: MAGIC.len(),
    };
    let version = r.u32("version")?;
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}, this build reads version {FORMAT_VERSION}"
        ));
    }
    let (body, digest) = bytes.split_at(bytes.len() - 32);
    if Sha256::digest(body).as_slice() != digest {
        return Err("checksum mismatch (truncated or corrupted file)".into());
    }
    let mut r = Reader {
        bytes: body,
        at: r.at,
    };
    let hash = String::from_utf8(r.take(64, "hash")?.to_vec()).map_err(|_| "hash is not ASCII")?;
    let (alpha, beta) = (r.f64("alpha")?, r.f64("beta")?);
    let (phi, phi_beta) = (r.f64("phi")?, r.f64("phi_beta")?);
    let n = r.u32("N")? as usize;
    let k = r.u32("K")? as usize;
    let uf_sweeps = r.u32("UF sweeps")? as usize;
    let uf_residual = r.f64("UF residual")?;
    let layers = (k + 1).checked_mul(n).ok_or("size overflow")?;
    let worst = r.f64s(k + 1, "worst values")?;
    let cf = r.f32s(layers, "CF values")?;
    let pre = r.f32s(layers, "pre-abort values")?;
    let out_of_horizon = r.f32s(n, "out-of-horizon values")?;
    let uf = r.f32s(n, "UF values")?;
    let toml_len = r.u32("parameter text length")? as usize;
    r.take(toml_len, "parameter text")?;
    if r.at != body.len() {
        return Err(format!("{} unexpected trailing bytes", body.len() - r.at));
    }
    let values = StoredValues {
        cf,
        pre,
        out_of_horizon,
        uf,
        worst,
        phi,
        phi_beta,
        uf_sweeps,
        uf_residual,
    };
    Ok(FileContents {
        hash,
        alpha,
        beta,
        n,
        k,
        values,
    })
}
