//! Airborne dust after blasting or tipping, as the simulator renders it:
//! veiling light and lit specks in the RGB image, returns near the camera
//! and dropouts in the ToF cloud. A leaf: the world says how much, the
//! renderer draws it.

/// Airborne dust after blasting or tipping.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Dust {
    #[default]
    None,
    Light,
    Heavy,
}

impl Dust {
    /// Share of veiling light added to every RGB pixel.
    pub(super) fn haze(self) -> f64 {
        match self {
            Dust::None => 0.0,
            Dust::Light => 0.06,
            Dust::Heavy => 0.18,
        }
    }
    /// Share of RGB pixels showing a lit dust particle.
    pub(super) fn rgb_specks(self) -> f64 {
        match self {
            Dust::None => 0.0,
            Dust::Light => 2e-4,
            Dust::Heavy => 2e-3,
        }
    }
    /// Share of ToF pixels returning from dust near the camera.
    pub(super) fn tof_specks(self) -> f64 {
        match self {
            Dust::None => 0.0,
            Dust::Light => 0.002,
            Dust::Heavy => 0.01,
        }
    }
    /// Extra share of ToF pixels without a usable return.
    pub(super) fn tof_dropouts(self) -> f64 {
        match self {
            Dust::None => 0.0,
            Dust::Light => 0.005,
            Dust::Heavy => 0.03,
        }
    }
}
