//! Checkpoints: one file, written atomically (temp file + rename), holding the resolved
//! configuration and the exact binary state, so a resumed run is bit-identical.
//!
//! Layout: b"FDSCKPT1", u64 LE length of the JSON header, the header, then f64 LE arrays
//! nodes, nodes0, u, y (3 per P_k node), h (1 per P_k node), p (1 per P_{k−1} node), u^{n−1}
//! (3 per P_k node, when the header's n_u_prev says so), then the BDF2 history Y^{n−1} and
//! u^{n−2} (3 per P_k node each, when n_y_prev and n_u_prev2 say so).

use super::{Extrema, RunConfig};
use crate::fe::geometry::Vec3;
use crate::scheme::{Diagnostics, State};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Checkpoint file name inside a run directory.
pub const FILE: &str = "checkpoint.bin";
const MAGIC: &[u8; 8] = b"FDSCKPT1";

/// Errors reading or writing a checkpoint.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// I/O.
    #[error(transparent)]
    Io(#[from] crate::io::atomic::IoError),
    /// The file is not a valid checkpoint.
    #[error("checkpoint {path}: {msg}")]
    Invalid {
        /// Path.
        path: String,
        /// What is wrong.
        msg: String,
    },
}

/// Everything needed to continue a run.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    /// Resolved configuration.
    pub config: RunConfig,
    /// State (u, y, h, p, step, t, λ).
    pub state: State,
    /// X^n.
    pub nodes: Vec<Vec3>,
    /// X⁰.
    pub nodes0: Vec<Vec3>,
    /// Diagnostics at t = 0.
    pub diag0: Diagnostics,
    /// Running extrema.
    pub extrema: Extrema,
    /// Wall seconds so far.
    pub wall_seconds: f64,
    /// τ of the next step (adaptive runs change it).
    pub tau: f64,
    /// The step-size controller's state.
    pub control: super::controller::ControllerState,
    /// Remeshing thresholds (remeshing runs).
    pub remesh: Option<crate::mesh::remesh::RemeshParams>,
    /// The triangulation of a remeshing run (it is not the mesh file's any more).
    pub triangles: Option<Vec<[usize; 3]>>,
    /// The drift correction's (area, volume) targets.
    pub targets: Option<(f64, f64)>,
}

#[derive(Serialize, Deserialize)]
struct Header {
    config: RunConfig,
    step: usize,
    t: f64,
    lambda: f64,
    #[serde(default)]
    prev_tau: f64,
    #[serde(default)]
    tau: f64,
    n_nodes: usize,
    n_pressure: usize,
    diag0: Diagnostics,
    extrema: Extrema,
    wall_seconds: f64,
    #[serde(default)]
    control: super::controller::ControllerState,
    /// Length of u^{n−1} (0: none), stored after p.
    #[serde(default)]
    n_u_prev: usize,
    /// BDF2 history: τ_{n−2}, and the lengths of Y^{n−1} and u^{n−2} (0: none), stored
    /// after u^{n−1}.
    #[serde(default)]
    prev_tau2: f64,
    #[serde(default)]
    n_y_prev: usize,
    #[serde(default)]
    n_u_prev2: usize,
    #[serde(default)]
    remesh: Option<crate::mesh::remesh::RemeshParams>,
    #[serde(default)]
    triangles: Option<Vec<[usize; 3]>>,
    #[serde(default)]
    targets: Option<(f64, f64)>,
    /// The drift correction's horizon of the last step (0 in checkpoints written before it
    /// existed: the next step then takes max(τ_n, τ_{n−1})).
    #[serde(default)]
    drift_horizon: f64,
}

/// The fields of the header that serialize as JSON null: the non-finite numbers, and the
/// options that are None (listed too; the message says which kind to look for).
fn non_finite_fields(header: &Header) -> Vec<String> {
    fn walk(v: &serde_json::Value, path: &str, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Null => out.push(path.to_string()),
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(x, &format!("{path}[{i}]"), out);
                }
            }
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(x, &p, out);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    if let Ok(v) = serde_json::to_value(header) {
        walk(&v, "", &mut out);
    }
    out
}

/// Writes a checkpoint atomically.
pub fn write(path: &Path, ck: &Checkpoint) -> Result<(), CheckpointError> {
    let header = Header {
        config: ck.config.clone(),
        step: ck.state.step,
        t: ck.state.t,
        lambda: ck.state.lambda,
        prev_tau: ck.state.prev_tau,
        tau: ck.tau,
        n_nodes: ck.nodes.len(),
        n_pressure: ck.state.p.len(),
        diag0: ck.diag0,
        extrema: ck.extrema,
        wall_seconds: ck.wall_seconds,
        control: ck.control,
        n_u_prev: ck.state.u_prev.len(),
        prev_tau2: ck.state.prev_tau2,
        n_y_prev: ck.state.y_prev.len(),
        n_u_prev2: ck.state.u_prev2.len(),
        remesh: ck.remesh,
        triangles: ck.triangles.clone(),
        targets: ck.targets,
        drift_horizon: ck.state.drift_horizon,
    };
    let json = serde_json::to_vec(&header).map_err(|e| CheckpointError::Invalid {
        path: path.display().to_string(),
        msg: e.to_string(),
    })?;
    // JSON has no ∞ or NaN: serde_json writes them as null, and the header would not read
    // back (a q_t_max = ∞ once made every checkpoint of remeshed runs unloadable). Refuse
    // to write such a header, naming the fields.
    if let Err(e) = serde_json::from_slice::<Header>(&json) {
        return Err(CheckpointError::Invalid {
            path: path.display().to_string(),
            msg: format!(
                "the header would not read back ({e}): a non-finite number (∞ or NaN) among \
                 {}; JSON cannot hold it",
                non_finite_fields(&header).join(", ")
            ),
        });
    }
    let n = ck.nodes.len();
    let mut buf = Vec::with_capacity(16 + json.len() + 8 * (14 * n + ck.state.p.len()));
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(&(json.len() as u64).to_le_bytes());
    buf.extend_from_slice(&json);
    for arr in [&ck.nodes, &ck.nodes0, &ck.state.u, &ck.state.y] {
        for v in arr.iter() {
            for c in v {
                buf.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    for v in ck.state.h.iter().chain(&ck.state.p) {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    for v in ck
        .state
        .u_prev
        .iter()
        .chain(&ck.state.y_prev)
        .chain(&ck.state.u_prev2)
    {
        for c in v {
            buf.extend_from_slice(&c.to_le_bytes());
        }
    }
    crate::io::atomic::write_atomic(path, &buf)?;
    Ok(())
}

/// The checkpoint file `path` names: `path` itself, or the checkpoint inside a run
/// directory.
pub fn locate(path: &Path) -> std::path::PathBuf {
    if path.is_dir() {
        path.join(FILE)
    } else {
        path.to_path_buf()
    }
}

/// The checkpoint `path` names ([`locate`]), as `--start` reads it.
pub fn read_start(path: &Path) -> Result<Checkpoint, CheckpointError> {
    read(&locate(path))
}

/// Reads and checks a checkpoint.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bad = |msg: &str| CheckpointError::Invalid {
        path: path.display().to_string(),
        msg: msg.to_string(),
    };
    let bytes = std::fs::read(path).map_err(|e| bad(&format!("cannot read: {e}")))?;
    if bytes.len() < 16 || &bytes[..8] != MAGIC {
        return Err(bad("not an fds-gpu checkpoint (bad magic)"));
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&bytes[8..16]);
    let hlen = u64::from_le_bytes(len8) as usize;
    let hend = 16usize
        .checked_add(hlen)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| bad("truncated header"))?;
    let h: Header =
        serde_json::from_slice(&bytes[16..hend]).map_err(|e| bad(&format!("header: {e}")))?;
    let n = h.n_nodes;
    let need = n
        .checked_mul(13)
        .and_then(|x| x.checked_add(h.n_pressure))
        .and_then(|x| x.checked_add(h.n_u_prev.checked_mul(3)?))
        .and_then(|x| x.checked_add(h.n_y_prev.checked_mul(3)?))
        .and_then(|x| x.checked_add(h.n_u_prev2.checked_mul(3)?))
        .and_then(|x| x.checked_mul(8))
        .ok_or_else(|| bad("sizes overflow"))?;
    if bytes.len() - hend != need {
        return Err(bad(&format!(
            "expected {need} bytes of state after the header, found {}",
            bytes.len() - hend
        )));
    }
    let mut vals = bytes[hend..].chunks_exact(8).map(|c| {
        let mut b = [0u8; 8];
        b.copy_from_slice(c);
        f64::from_le_bytes(b)
    });
    fn vec3(vals: &mut impl Iterator<Item = f64>, count: usize) -> Vec<Vec3> {
        (0..count)
            .map(|_| {
                [
                    vals.next().unwrap_or(f64::NAN),
                    vals.next().unwrap_or(f64::NAN),
                    vals.next().unwrap_or(f64::NAN),
                ]
            })
            .collect()
    }
    let nodes = vec3(&mut vals, n);
    let nodes0 = vec3(&mut vals, n);
    let u = vec3(&mut vals, n);
    let y = vec3(&mut vals, n);
    let hvals: Vec<f64> = (0..n).map(|_| vals.next().unwrap_or(f64::NAN)).collect();
    let p: Vec<f64> = (0..h.n_pressure)
        .map(|_| vals.next().unwrap_or(f64::NAN))
        .collect();
    let u_prev = vec3(&mut vals, h.n_u_prev);
    let y_prev = vec3(&mut vals, h.n_y_prev);
    let u_prev2 = vec3(&mut vals, h.n_u_prev2);
    let tau = if h.tau > 0.0 { h.tau } else { h.config.tau };
    Ok(Checkpoint {
        config: h.config,
        state: State {
            step: h.step,
            t: h.t,
            u,
            y,
            h: hvals,
            p,
            lambda: h.lambda,
            prev_tau: h.prev_tau,
            u_prev,
            prev_tau2: h.prev_tau2,
            y_prev,
            u_prev2,
            drift_horizon: h.drift_horizon,
        },
        nodes,
        nodes0,
        diag0: h.diag0,
        extrema: h.extrema,
        wall_seconds: h.wall_seconds,
        tau,
        control: h.control,
        remesh: h.remesh,
        triangles: h.triangles,
        targets: h.targets,
    })
}
