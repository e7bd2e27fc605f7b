//! Graph shift operators and polynomial filters h(A) = Σ_l h_l A^l, applied to the
//! coordinates by sparse matrix-vector products (Horner's scheme): `gpu.rs` drives
//! `graph_matvec.wgsl`, `cpu.rs` is its mirror on a [`Graph`](crate::graph::Graph) in input
//! order.

mod cpu;
mod gpu;

pub use cpu::{
    linear_row_norms_cpu, low_pass_row_norms_cpu, matvec3_cpu, matvec_cpu, polynomial_cpu, polynomial_of_cpu,
};
#[cfg(feature = "bench")]
pub(crate) use gpu::submit_matvecs;
pub(crate) use gpu::{add_squares_into, finish_on_gpu, new_status, polynomial_of, status_ok, upload_signal};
pub use gpu::{
    linear_row_norms_on_gpu, low_pass_row_norms_on_gpu, polynomial_on_gpu, squared_norms_on_gpu, to_input_order,
};

use crate::error::{invalid, Error, Result};
use pcresample_shaders::consts::{OP_LAPLACIAN, OP_NORMALIZED, OP_TRANSITION, OP_WEIGHTS};
use std::fmt;
use std::str::FromStr;

/// A graph shift operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Operator {
    /// W.
    Weights,
    /// D⁻¹W (the default).
    #[default]
    Transition,
    /// D^-½ W D^-½.
    Normalized,
    /// D − W.
    Laplacian,
}

impl Operator {
    /// The operator's code in graph_matvec.wgsl and graph_probes.wgsl.
    pub fn code(self) -> u32 {
        match self {
            Self::Weights => OP_WEIGHTS,
            Self::Transition => OP_TRANSITION,
            Self::Normalized => OP_NORMALIZED,
            Self::Laplacian => OP_LAPLACIAN,
        }
    }
}

impl FromStr for Operator {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Ok(match s {
            "W" | "weights" => Self::Weights,
            "transition" => Self::Transition,
            "normalized" => Self::Normalized,
            "laplacian" => Self::Laplacian,
            _ => {
                return Err(invalid(
                    "operator",
                    s,
                    "expected W, transition, normalized or laplacian",
                ))
            }
        })
    }
}

impl fmt::Display for Operator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Weights => "W",
            Self::Transition => "transition",
            Self::Normalized => "normalized",
            Self::Laplacian => "laplacian",
        })
    }
}

/// Most coefficients of a polynomial filter.
pub const MAX_TAPS: usize = 16;

/// h(A) = Σ_l h_l A^l with up to [`MAX_TAPS`] coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polynomial {
    taps: [f32; MAX_TAPS],
    len: usize,
    /// The shift operator A.
    pub operator: Operator,
}

impl Polynomial {
    /// The polynomial with coefficients h_0, h_1, ... (1 to 16 of them, finite).
    pub fn new(coefficients: &[f32], operator: Operator) -> Result<Self> {
        if coefficients.is_empty() || coefficients.len() > MAX_TAPS || !coefficients.iter().all(|c| c.is_finite()) {
            return Err(invalid(
                "polynomial",
                format!("{coefficients:?}"),
                format!("1 to {MAX_TAPS} finite coefficients"),
            ));
        }
        let mut taps = [0.0; MAX_TAPS];
        taps[..coefficients.len()].copy_from_slice(coefficients);
        Ok(Self {
            taps,
            len: coefficients.len(),
            operator,
        })
    }

    /// h_0, h_1, ...
    pub fn coefficients(&self) -> &[f32] {
        &self.taps[..self.len]
    }
}

/// The Haar low-pass I + D^-½ W D^-½ as a polynomial.
fn low_pass() -> Polynomial {
    Polynomial::new(&[1.0, 1.0], Operator::Normalized).expect("valid taps")
}

/// The two taps (h0, h1) of a one- or two-tap polynomial.
fn linear_taps(p: &Polynomial) -> (f32, f32) {
    let t = p.coefficients();
    (t[0], t.get(1).copied().unwrap_or(0.0))
}
