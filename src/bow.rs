//! The bow–string junction: the load line of the string meets the friction law
//! (`physics.md` §3.2, §3.6), and the per-sample record the paper plots.
//!
//! With `d = v_bow − v_h` and load slope `Z = 2·Z_e`, the force that would hold the string to the
//! bow is `f_stick = Z·d`. Under a Coulomb law at coefficient μ (the thermal model, μ frozen at
//! the previous step's temperature) the junction has exactly one solution:
//! stick if `|f_stick| ≤ μ·F`, else slip with `f = μ·F·sgn(d)`; then `v = v_h + f/Z`.
//!
//! ```
//! use rosin::bow::{coulomb, ContactState};
//! let (f, s) = coulomb(0.05, 0.842, 1.0, 0.3);
//! assert_eq!(s, ContactState::Stick);
//! assert!((f - 0.842 * 0.05).abs() < 1e-12);
//! let (f, s) = coulomb(1.0, 0.842, 1.0, 0.3);
//! assert_eq!(s, ContactState::Slip);
//! assert!((f - 0.3).abs() < 1e-12);
//! ```

/// What the bow did at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ContactState {
    /// Bow off the string (no normal force).
    #[default]
    Lifted,
    /// String moving with the bow.
    Stick,
    /// String sliding under the bow.
    Slip,
    /// Sliding, but the friction-curve solver hit its iteration cap (its last iterate is used).
    NotConverged,
}

impl ContactState {
    /// Whether the string slides (including unconverged slips).
    pub fn is_slipping(self) -> bool {
        matches!(self, ContactState::Slip | ContactState::NotConverged)
    }
}

/// The quantities the paper plots, at one (internal-rate) sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Frame {
    /// Force on the bridge (N): 2·Z0 times the transverse wave leaving the bow toward the bridge
    /// (it reaches the bridge βL/c later). This is the audio output.
    pub bridge_force_n: f64,
    /// String (surface) velocity at the bow (m/s), Fig. 2a.
    pub v_string_m_per_s: f64,
    /// Transverse velocity wave leaving the bow toward the bridge (m/s), Fig. 2b.
    pub v_out_bridge_m_per_s: f64,
    /// Sliding velocity `v_rel = v_string − v_bow` (m/s); 0 while sticking.
    pub v_rel_m_per_s: f64,
    /// Contact temperature rise above ambient (K), Fig. 2c (thermal model; 0 for the curve).
    pub temperature_rise_k: f64,
    /// Friction coefficient |f|/F (Fig. 2d); NaN-free, 0 with the bow lifted.
    pub friction_coefficient: f64,
    /// Friction force of the bow on the string (N).
    pub friction_force_n: f64,
    /// Bow velocity at this sample (m/s).
    pub v_bow_m_per_s: f64,
    /// Bow force at this sample (N).
    pub bow_force_n: f64,
    /// Stick/slip state.
    pub contact: ContactState,
}

/// Coulomb junction at coefficient `mu`: returns the friction force (N) and the state.
/// Inputs: `d = v_bow − v_h` (m/s), `load_slope = 2·Z_e` (kg/s), bow force (N, > 0).
#[inline]
pub fn coulomb(d: f64, load_slope: f64, force_n: f64, mu: f64) -> (f64, ContactState) {
    let f_stick = load_slope * d;
    let limit = mu * force_n;
    if f_stick.abs() <= limit {
        (f_stick, ContactState::Stick)
    } else {
        (limit.copysign(d), ContactState::Slip)
    }
}
