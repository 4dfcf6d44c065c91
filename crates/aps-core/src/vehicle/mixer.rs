//! The motor mixer: motor forces ⇄ the paper's inputs U = [u1, u2, u3, u4].

use nalgebra::{Matrix4, Vector4};

use super::Rotor;
use crate::error::VehicleError;

/// The linear map U = M·F between motor forces F and the paper's inputs, and its inverse.
///
/// Rows of M: u1 = ΣFᵢ; u2 = Σ yᵢFᵢ / l; u3 = −Σ xᵢFᵢ / l; u4 = Σ sᵢκFᵢ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixer {
    m: Matrix4<f64>,
    m_inv: Matrix4<f64>,
}

impl Mixer {
    /// Builds the mixer of a rotor layout; rejects layouts that cannot produce every input
    /// (e.g. all rotors on a line, or every rotor spinning the same way).
    pub fn new(rotors: &[Rotor; 4], arm_length: f64, kappa: f64) -> Result<Self, VehicleError> {
        let mut m = Matrix4::zeros();
        for (i, r) in rotors.iter().enumerate() {
            m[(0, i)] = 1.0;
            m[(1, i)] = r.position.y / arm_length;
            m[(2, i)] = -r.position.x / arm_length;
            m[(3, i)] = r.spin * kappa;
        }
        if !m.iter().all(|v| v.is_finite()) {
            return Err(VehicleError::Invalid {
                parameter: "arm_length",
                message: format!(
                    "rotor positions divided by the arm length {arm_length:e} m overflow; give the arm length in metres"
                ),
            });
        }
        // Judge invertibility on a scale-free copy (rows normalised), so tiny vehicles pass.
        let mut scaled = m;
        for r in 0..4 {
            let n = scaled.row(r).norm();
            if n > 0.0 {
                scaled.row_mut(r).scale_mut(1.0 / n);
            }
        }
        // A bounded number of SVD sweeps: nalgebra's unbounded one need not end on extreme
        // inputs (found by fuzzing the vehicle TOML).
        let rcond = scaled
            .try_svd(false, false, f64::EPSILON, 1000)
            .map(|svd| svd.singular_values.min() / svd.singular_values.max())
            .unwrap_or(0.0);
        let m_inv = m.try_inverse().filter(|_| rcond > 1e-9).ok_or_else(|| VehicleError::Invalid {
            parameter: "rotors",
            message: "the rotor layout cannot produce independent thrust, roll, pitch and yaw \
                      (rotors collinear, or spins not alternating); check rotor positions and spin signs"
                .to_string(),
        })?;
        Ok(Self { m, m_inv })
    }

    /// The matrix M (U = M·F).
    pub fn matrix(&self) -> &Matrix4<f64> {
        &self.m
    }

    /// The inverse M⁻¹ (F = M⁻¹·U).
    pub fn inverse(&self) -> &Matrix4<f64> {
        &self.m_inv
    }

    /// U = M·F.
    pub fn controls_from_forces(&self, forces: &Vector4<f64>) -> Vector4<f64> {
        self.m * forces
    }

    /// F = M⁻¹·U (unsaturated: entries may leave [0, F_max]).
    pub fn forces_from_controls(&self, controls: &Vector4<f64>) -> Vector4<f64> {
        self.m_inv * controls
    }
}
