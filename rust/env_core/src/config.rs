//! Typed, serde-(de)serialisable configuration of every component, validated once at construction.
//!
//! Every struct's `Default` is the bench of the paper (Sec. IV-A, IV-D) as described in the
//! project's issues. Units are SI unless the name says otherwise (`speed_mm_s`, `*_hz`, `*_px`).

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, EnvError};

/// Checks `lo <= v <= hi` (and finiteness), naming the field on failure.
pub(crate) fn check_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("{v} is outside the allowed range [{lo}, {hi}]")))
    }
}

fn check_int(field: &str, v: u32, lo: u32, hi: u32) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("{v} is outside the allowed range [{lo}, {hi}]")))
    }
}

/// The rough, porous plate: a heightfield of `length_m` × `width_m` centred at the origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlateConfig {
    /// Extent along x (the linear track's direction), m.
    pub length_m: f64,
    /// Extent along y, m.
    pub width_m: f64,
    /// Heightfield cell size, m. Smaller resolves finer roughness at a memory cost.
    pub cell_m: f64,
    /// RMS height of the seeded roughness, m (0–0.5 mm).
    pub roughness_rms_m: f64,
    /// Correlation length of the roughness (Gaussian-filtered noise), m.
    pub roughness_correlation_m: f64,
    /// Pores per square metre (shallow round pits, as on a porous plate).
    pub pore_density_per_m2: f64,
    /// Pore radius, m.
    pub pore_radius_m: f64,
    /// Pore depth, m.
    pub pore_depth_m: f64,
    /// Seed of the plate's surface, kept apart from the episode seed so that one plate can be
    /// reused across episodes (`None`: derived from the episode seed, a new plate each reset).
    pub surface_seed: Option<u64>,
}

impl Default for PlateConfig {
    fn default() -> Self {
        Self {
            length_m: 0.40,
            width_m: 0.15,
            cell_m: 0.0005,
            roughness_rms_m: 1.0e-4,
            roughness_correlation_m: 1.0e-3,
            pore_density_per_m2: 3000.0,
            pore_radius_m: 0.5e-3,
            pore_depth_m: 0.15e-3,
            surface_seed: Some(0),
        }
    }
}

impl PlateConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_range("plate.length_m", self.length_m, 0.05, 2.0)?;
        check_range("plate.width_m", self.width_m, 0.05, 1.0)?;
        check_range("plate.cell_m", self.cell_m, 1.0e-4, 2.0e-3)?;
        check_range("plate.roughness_rms_m", self.roughness_rms_m, 0.0, 5.0e-4)?;
        check_range("plate.roughness_correlation_m", self.roughness_correlation_m, 1.0e-4, 1.0e-2)?;
        check_range("plate.pore_density_per_m2", self.pore_density_per_m2, 0.0, 1.0e5)?;
        check_range("plate.pore_radius_m", self.pore_radius_m, 0.0, 3.0e-3)?;
        check_range("plate.pore_depth_m", self.pore_depth_m, 0.0, 1.0e-3)?;
        let cells = (self.length_m / self.cell_m) * (self.width_m / self.cell_m);
        if cells > 4.0e6 {
            return Err(ConfigError::new(
                "plate.cell_m",
                format!("{} gives {cells:.0} cells; at most 4e6 are allowed", self.cell_m),
            ));
        }
        Ok(())
    }
}

/// One M8 nut: a hexagonal prism standing on the plate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NutConfig {
    /// Centre on the plate (x, y), m.
    pub position_m: [f64; 2],
    /// Rotation about the plate normal, rad (0: two flats face ±y, a corner leads along x).
    pub yaw_rad: f64,
}

impl Default for NutConfig {
    fn default() -> Self {
        Self { position_m: [0.0, 0.0], yaw_rad: 0.0 }
    }
}

/// The nut obstacles on the track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NutsConfig {
    /// The nuts; default: two, at 1/3 and 2/3 of the default linear track.
    pub nuts: Vec<NutConfig>,
    /// Width across flats, m (M8: 13 mm).
    pub across_flats_m: f64,
    /// Height, m (M8: 6.5 mm).
    pub height_m: f64,
}

impl Default for NutsConfig {
    fn default() -> Self {
        let track = TrajectoryConfig::default();
        let x0 = track.line_start_m[0];
        let nut_at = |f: f64| NutConfig {
            position_m: [x0 + f * track.line_length_m, track.line_start_m[1]],
            yaw_rad: 0.0,
        };
        Self {
            nuts: vec![nut_at(1.0 / 3.0), nut_at(2.0 / 3.0)],
            across_flats_m: 0.013,
            height_m: 0.0065,
        }
    }
}

impl NutsConfig {
    fn validate(&self, plate: &PlateConfig) -> Result<(), ConfigError> {
        if self.nuts.len() > 16 {
            return Err(ConfigError::new(
                "nuts.nuts",
                format!("{} nuts; at most 16 are allowed", self.nuts.len()),
            ));
        }
        check_range("nuts.across_flats_m", self.across_flats_m, 2.0e-3, 0.05)?;
        check_range("nuts.height_m", self.height_m, 0.5e-3, 0.02)?;
        for (i, nut) in self.nuts.iter().enumerate() {
            let hx = plate.length_m / 2.0;
            let hy = plate.width_m / 2.0;
            check_range(&format!("nuts.nuts[{i}].position_m[0]"), nut.position_m[0], -hx, hx)?;
            check_range(&format!("nuts.nuts[{i}].position_m[1]"), nut.position_m[1], -hy, hy)?;
            check_range(&format!("nuts.nuts[{i}].yaw_rad"), nut.yaw_rad, -10.0, 10.0)?;
        }
        Ok(())
    }
}

/// Which path the sensor follows over the plate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryKind {
    /// Straight along +x from `line_start_m`, `line_length_m` long.
    Line,
    /// Once around a circle of `circle_radius_m` about `circle_centre_m`, counter-clockwise.
    Circle,
}

/// The tangential motion: path and speed (the robot holds it exactly; only the normal is controlled).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrajectoryConfig {
    pub kind: TrajectoryKind,
    /// Tangential speed, mm/s (the paper: 20, 50, 100, 150; 1–300 allowed).
    pub speed_mm_s: f64,
    /// Time to ramp up to speed from rest at the start, s (a real arm cannot jump in velocity).
    pub ramp_s: f64,
    pub line_start_m: [f64; 2],
    pub line_length_m: f64,
    pub circle_centre_m: [f64; 2],
    pub circle_radius_m: f64,
}

/// The robot's maximum tangential speed, to which `speed_pct` refers (mm/s).
pub const ROBOT_MAX_SPEED_MM_S: f64 = 1000.0;

impl Default for TrajectoryConfig {
    fn default() -> Self {
        Self {
            kind: TrajectoryKind::Line,
            speed_mm_s: 20.0,
            ramp_s: 0.05,
            line_start_m: [-0.15, 0.0],
            line_length_m: 0.30,
            circle_centre_m: [0.0, 0.0],
            circle_radius_m: 0.05,
        }
    }
}

impl TrajectoryConfig {
    /// Sets the speed as a percentage of the robot's 1000 mm/s maximum (the paper's 2, 5, 10, 15 %).
    pub fn with_speed_pct(mut self, pct: f64) -> Self {
        self.speed_mm_s = pct * ROBOT_MAX_SPEED_MM_S / 100.0;
        self
    }

    fn validate(&self, plate: &PlateConfig) -> Result<(), ConfigError> {
        check_range("trajectory.speed_mm_s", self.speed_mm_s, 1.0, 300.0)?;
        check_range("trajectory.ramp_s", self.ramp_s, 0.0, 2.0)?;
        check_range("trajectory.line_length_m", self.line_length_m, 0.01, 2.0)?;
        check_range("trajectory.circle_radius_m", self.circle_radius_m, 0.005, 0.5)?;
        let (hx, hy) = (plate.length_m / 2.0, plate.width_m / 2.0);
        // The dome's contact patch (up to ~12 mm radius at 10 N) must stay on the plate.
        let margin = 0.015;
        let inside = |field: &str, x: f64, y: f64| -> Result<(), ConfigError> {
            if x.abs() <= hx - margin && y.abs() <= hy - margin {
                Ok(())
            } else {
                Err(ConfigError::new(field, format!("the path reaches ({x:.3}, {y:.3}) m, off the plate (keep {margin} m from its edges)")))
            }
        };
        match self.kind {
            TrajectoryKind::Line => {
                let [x0, y0] = self.line_start_m;
                inside("trajectory.line_start_m", x0, y0)?;
                inside("trajectory.line_length_m", x0 + self.line_length_m, y0)?;
            }
            TrajectoryKind::Circle => {
                let [cx, cy] = self.circle_centre_m;
                let r = self.circle_radius_m;
                inside("trajectory.circle_radius_m", cx.abs() + r, cy.abs() + r)?;
            }
        }
        Ok(())
    }
}

/// Friction with a Stribeck drop g(v) = μk + (μs − μk)·exp(−|v|/vs), realised as a LuGre
/// bristle model on the skin patch; all σ's are per newton of normal load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrictionConfig {
    /// Static (breakaway) friction coefficient.
    pub mu_static: f64,
    /// Coulomb (kinetic, high-speed) friction coefficient.
    pub mu_kinetic: f64,
    /// Stribeck velocity: the scale of the drop from static to kinetic, m/s.
    pub stribeck_speed_m_s: f64,
    /// Bristle stiffness σ0 per unit normal pressure, 1/m (LuGre σ0 / normal load).
    pub bristle_stiffness_per_m: f64,
    /// Bristle damping σ1 per unit normal pressure, s/m.
    pub bristle_damping_s_per_m: f64,
    /// Viscous friction σ2 per unit normal pressure, s/m: grows with slip speed.
    pub viscous_s_per_m: f64,
}

impl Default for FrictionConfig {
    fn default() -> Self {
        Self {
            mu_static: 0.75,
            mu_kinetic: 0.45,
            stribeck_speed_m_s: 0.03,
            bristle_stiffness_per_m: 20000.0,
            bristle_damping_s_per_m: 0.1,
            viscous_s_per_m: 0.3,
        }
    }
}

impl FrictionConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_range("tactip.friction.mu_kinetic", self.mu_kinetic, 0.0, 2.0)?;
        check_range("tactip.friction.mu_static", self.mu_static, self.mu_kinetic, 3.0)?;
        check_range("tactip.friction.stribeck_speed_m_s", self.stribeck_speed_m_s, 1.0e-4, 1.0)?;
        check_range(
            "tactip.friction.bristle_stiffness_per_m",
            self.bristle_stiffness_per_m,
            10.0,
            1.0e6,
        )?;
        check_range(
            "tactip.friction.bristle_damping_s_per_m",
            self.bristle_damping_s_per_m,
            0.0,
            1.0e3,
        )?;
        check_range("tactip.friction.viscous_s_per_m", self.viscous_s_per_m, 0.0, 1.0e3)?;
        Ok(())
    }
}

/// Number of pins on the TacTip's inner skin (hexagonal layouts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PinLayout {
    /// 127 pins: 7 hexagonal rings around the centre pin.
    #[serde(rename = "127")]
    Pins127,
    /// 331 pins: 11 rings.
    #[serde(rename = "331")]
    Pins331,
}

impl PinLayout {
    pub fn count(self) -> usize {
        match self {
            PinLayout::Pins127 => 127,
            PinLayout::Pins331 => 331,
        }
    }
    /// Hexagonal rings around the centre pin: 1 + 3 n (n + 1) pins.
    pub fn rings(self) -> usize {
        match self {
            PinLayout::Pins127 => 6,
            PinLayout::Pins331 => 10,
        }
    }
}

/// The TacTip: a soft hemispherical dome and its elastomer (standard linear solid) and friction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TactipConfig {
    /// Dome radius, m.
    pub dome_radius_m: f64,
    pub pins: PinLayout,
    /// Spacing of the contact sample points over the dome, m.
    pub contact_spacing_m: f64,
    /// Largest polar angle of the dome that is sampled for contact, rad (the nut is 6.5 mm tall,
    /// so the dome's flank must be felt too).
    pub contact_max_polar_rad: f64,
    /// Static calibration: a press on the flat plate to `calib_depth_m` gives `calib_force_n`.
    pub calib_force_n: f64,
    pub calib_depth_m: f64,
    /// Local depth at which the elastomer starts to stiffen: the gel-filled dome bottoms out,
    /// p = k √δ (1 + (δ / δ_s)²). This is what makes a 6.5 mm nut push the sensor up.
    pub stiffening_depth_m: f64,
    /// Share of the instantaneous stiffness held by the relaxing (Maxwell) branch of the
    /// standard linear solid: the force relaxes to (1 − share) of its instantaneous value.
    pub relax_share: f64,
    /// Relaxation time of the Maxwell branch, s.
    pub relax_time_s: f64,
    /// Time constant with which the fast part of the visible skin deformation follows the
    /// contact, s: the first term of the visible skin's Prony series (its share is what
    /// `skin_memory.branches` leaves). Before skin memory v2 this was the only lag.
    pub skin_lag_s: f64,
    /// Shear stiffness of the skin between the rigid base and the contact patch at the
    /// calibration load, N/m (it grows with the cube root of the load, as Mindlin's does).
    pub shear_stiffness_n_m: f64,
    /// Shear damping of the skin, N·s/m.
    pub shear_damping_n_s_m: f64,
    /// Effective mass of the skin patch that sticks and slips, kg.
    pub patch_mass_kg: f64,
    pub friction: FrictionConfig,
    /// What the camera sees of the gel remembers the load history (never the force side).
    pub skin_memory: SkinMemoryConfig,
    /// Slow drift of the gel's temperature within an episode (visible stiffness only).
    pub drift: GelDriftConfig,
}

impl Default for TactipConfig {
    fn default() -> Self {
        Self {
            dome_radius_m: 0.020,
            pins: PinLayout::Pins127,
            contact_spacing_m: 0.0014,
            contact_max_polar_rad: 1.05,
            calib_force_n: 2.0,
            calib_depth_m: 0.002,
            stiffening_depth_m: 0.0025,
            relax_share: 0.3,
            relax_time_s: 0.08,
            skin_lag_s: FAST_SKIN_LAG_S,
            shear_stiffness_n_m: 800.0,
            shear_damping_n_s_m: 3.0,
            patch_mass_kg: 0.002,
            friction: FrictionConfig::default(),
            skin_memory: SkinMemoryConfig::default(),
            drift: GelDriftConfig::default(),
        }
    }
}

impl TactipConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_range("tactip.dome_radius_m", self.dome_radius_m, 0.005, 0.05)?;
        check_range("tactip.contact_spacing_m", self.contact_spacing_m, 3.0e-4, 3.0e-3)?;
        check_range(
            "tactip.contact_max_polar_rad",
            self.contact_max_polar_rad,
            0.3,
            std::f64::consts::FRAC_PI_2,
        )?;
        check_range("tactip.calib_force_n", self.calib_force_n, 0.1, 50.0)?;
        check_range("tactip.calib_depth_m", self.calib_depth_m, 2.0e-4, 0.01)?;
        check_range("tactip.stiffening_depth_m", self.stiffening_depth_m, 2.0e-4, 0.1)?;
        check_range("tactip.relax_share", self.relax_share, 0.0, 0.9)?;
        check_range("tactip.relax_time_s", self.relax_time_s, 1.0e-3, 10.0)?;
        check_range("tactip.skin_lag_s", self.skin_lag_s, 0.0, 1.0)?;
        check_range("tactip.shear_stiffness_n_m", self.shear_stiffness_n_m, 10.0, 1.0e5)?;
        check_range("tactip.shear_damping_n_s_m", self.shear_damping_n_s_m, 0.0, 1.0e3)?;
        check_range("tactip.patch_mass_kg", self.patch_mass_kg, 1.0e-4, 0.1)?;
        self.friction.validate()?;
        self.skin_memory.validate()?;
        self.drift.validate()
    }
}

/// Most slow branches of the visible skin's Prony series (the fast `skin_lag_s` term aside).
pub const MAX_SKIN_BRANCHES: usize = 3;

/// One slow creep branch of the visible skin: `share` of the visible indentation follows the
/// contact with time constant `time_s` (a generalised Maxwell / Prony term).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PronyBranch {
    pub share: f64,
    pub time_s: f64,
}

/// The visible skin's memory (see `skin_memory.rs`): a Prony series of creep branches for the
/// indentation with slower recovery than loading, shear creep of the pins, and pins that lag
/// the skin as a damped second-order follower. It moves only what the camera sees.
///
/// Sources. Soft silicone gels (Ecoflex 00-30, Sylgard 184 at low cure ratios, the TacTip's
/// Techtile / RTV gels) show stress relaxation and creep spread over decades of time, fitted by
/// Prony series with times from ~0.1 s to ~10 s and relaxing shares of 10–40 %; the shares and
/// times below sit in that range but are an assumption tuned with
/// `python -m tactile_gym.ffpm.frame_memory` (docs/results/sensor_memory.md) towards the
/// paper's Fig. 1c (a single frame tells the force well at low and badly at high sliding speed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkinMemoryConfig {
    /// Slow Prony branches (at most `MAX_SKIN_BRANCHES`, shares summing to at most 0.95).
    /// Default 0.3 @ 50 ms, 0.15 @ 0.2 s, 0.03 @ 2 s (assumption in the published range above;
    /// the fast `skin_lag_s` term keeps 0.52).
    pub branches: Vec<PronyBranch>,
    /// Recovery (unloading) is this many times slower than loading on every branch, so the
    /// same frame belongs to different forces on loading and unloading (hysteresis). 1 = none.
    /// Default 2 (assumption; gels recover from indentation slower than they creep in).
    pub unload_slowdown: f64,
    /// Fraction of the skin's elastic shear offset that creep adds on top under sustained
    /// slip, 0–1. Default 0.4 (assumption).
    pub shear_creep_share: f64,
    /// Slip distance over which shear creep builds up, m. Default 5 mm (assumption: a few
    /// contact radii).
    pub shear_creep_length_m: f64,
    /// Time constant of shear creep relaxing back at rest, s. Default 1.5 s (assumption).
    pub shear_creep_relax_s: f64,
    /// Natural frequency of the pins following the skin (marker inertia in the gel), Hz;
    /// 0 = pins follow the skin rigidly. Default 25 Hz (assumption: the gel-filled TacTip's
    /// markers settle within ~0.1 s after a tap).
    pub pin_natural_hz: f64,
    /// Damping ratio of that follower (under-damped, 0.05–0.95). Default 0.6 (assumption).
    pub pin_damping_ratio: f64,
}

/// Off by default: the `tactip-v1` skin (one lag, `skin_lag_s`), which renders the images the
/// shipped FFPM was trained on. [`SkinMemoryConfig::tactip_v2`] is the memory.
impl Default for SkinMemoryConfig {
    fn default() -> Self {
        Self {
            branches: Vec::new(),
            unload_slowdown: 1.0,
            shear_creep_share: 0.0,
            ..Self::tactip_v2()
        }
        .without_pin_lag()
    }
}

impl SkinMemoryConfig {
    /// The `tactip-v2` skin: three slow creep branches, slower recovery, shear creep, lagging
    /// pins (values and sources: docs/skin_memory.md).
    pub fn tactip_v2() -> Self {
        Self {
            branches: vec![
                PronyBranch { share: 0.3, time_s: 0.05 },
                PronyBranch { share: 0.15, time_s: 0.2 },
                PronyBranch { share: 0.03, time_s: 2.0 },
            ],
            unload_slowdown: 2.0,
            shear_creep_share: 0.4,
            shear_creep_length_m: 0.005,
            shear_creep_relax_s: 1.5,
            pin_natural_hz: 25.0,
            pin_damping_ratio: 0.6,
        }
    }

    fn without_pin_lag(self) -> Self {
        Self { pin_natural_hz: 0.0, ..self }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        if self.branches.len() > MAX_SKIN_BRANCHES {
            return Err(ConfigError::new(
                "tactip.skin_memory.branches",
                format!(
                    "{} branches; at most {MAX_SKIN_BRANCHES} are allowed",
                    self.branches.len()
                ),
            ));
        }
        for (k, b) in self.branches.iter().enumerate() {
            check_range(&format!("tactip.skin_memory.branches[{k}].share"), b.share, 0.0, 0.95)?;
            check_range(
                &format!("tactip.skin_memory.branches[{k}].time_s"),
                b.time_s,
                1e-3,
                100.0,
            )?;
        }
        let total: f64 = self.branches.iter().map(|b| b.share).sum();
        if total > 0.95 {
            return Err(ConfigError::new(
                "tactip.skin_memory.branches",
                format!("shares sum to {total}; at most 0.95 (the fast term keeps the rest)"),
            ));
        }
        check_range("tactip.skin_memory.unload_slowdown", self.unload_slowdown, 1.0, 20.0)?;
        check_range("tactip.skin_memory.shear_creep_share", self.shear_creep_share, 0.0, 1.0)?;
        check_range(
            "tactip.skin_memory.shear_creep_length_m",
            self.shear_creep_length_m,
            1e-4,
            1.0,
        )?;
        check_range(
            "tactip.skin_memory.shear_creep_relax_s",
            self.shear_creep_relax_s,
            1e-2,
            100.0,
        )?;
        if self.pin_natural_hz != 0.0 {
            check_range("tactip.skin_memory.pin_natural_hz", self.pin_natural_hz, 1.0, 200.0)?;
        }
        check_range("tactip.skin_memory.pin_damping_ratio", self.pin_damping_ratio, 0.05, 0.95)
    }
}

/// Slow drift of the gel within an episode: its temperature (the LEDs warm it, the room
/// changes) walks as a bounded Ornstein–Uhlenbeck process, drawn from the skin's own RNG stream
/// of the episode seed, and scales the visible stiffness (pin displacement per unit load).
///
/// Sources (assumptions in published ranges): silicone elastomers' modulus changes by
/// ~0.5–2 %/K near room temperature, and an LED-lit sensor housing warms by a few kelvin over
/// minutes of use.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GelDriftConfig {
    /// Stationary std of the gel temperature about nominal, K (0 = no drift). Default 1.5 K.
    pub temperature_std_k: f64,
    /// Correlation time of the walk, s. Default 30 s (episodes start at a stationary draw, so a
    /// short episode mostly sees a per-episode offset, a long one a slow drift).
    pub temperature_time_s: f64,
    /// Hard bound on the offset, K. Default 4 K.
    pub temperature_bound_k: f64,
    /// Relative change of the pins' displacement per kelvin (softer when warm). Default 0.02.
    pub gain_per_k: f64,
}

/// Off by default (`tactip-v1`); [`GelDriftConfig::tactip_v2`] is the drift.
impl Default for GelDriftConfig {
    fn default() -> Self {
        Self { temperature_std_k: 0.0, ..Self::tactip_v2() }
    }
}

impl GelDriftConfig {
    /// The `tactip-v2` gel drift (docs/skin_memory.md).
    pub fn tactip_v2() -> Self {
        Self {
            temperature_std_k: 1.5,
            temperature_time_s: 30.0,
            temperature_bound_k: 4.0,
            gain_per_k: 0.02,
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        check_range("tactip.drift.temperature_std_k", self.temperature_std_k, 0.0, 10.0)?;
        check_range("tactip.drift.temperature_time_s", self.temperature_time_s, 0.1, 3600.0)?;
        check_range("tactip.drift.temperature_bound_k", self.temperature_bound_k, 0.0, 20.0)?;
        check_range("tactip.drift.gain_per_k", self.gain_per_k, -0.1, 0.1)?;
        if self.gain_per_k.abs() * self.temperature_bound_k >= 0.5 {
            return Err(ConfigError::new(
                "tactip.drift.gain_per_k",
                format!(
                    "{} per K over ±{} K would scale the pins by ±50 % or more",
                    self.gain_per_k, self.temperature_bound_k
                ),
            ));
        }
        Ok(())
    }
}

/// The robot's normal axis: a velocity servo with latency, a first-order loop and limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// Commands take effect this many control ticks after they are sent.
    pub latency_ticks: u32,
    /// Time constant of the first-order velocity loop, s.
    pub time_constant_s: f64,
    /// Normal velocity limit, m/s.
    pub max_velocity_m_s: f64,
    /// Normal acceleration limit, m/s².
    pub max_accel_m_s2: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            latency_ticks: 2,
            time_constant_s: 0.025,
            max_velocity_m_s: 0.1,
            max_accel_m_s2: 3.0,
        }
    }
}

impl RobotConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_int("robot.latency_ticks", self.latency_ticks, 0, 50)?;
        check_range("robot.time_constant_s", self.time_constant_s, 0.0, 1.0)?;
        check_range("robot.max_velocity_m_s", self.max_velocity_m_s, 1.0e-4, 1.0)?;
        check_range("robot.max_accel_m_s2", self.max_accel_m_s2, 1.0e-3, 100.0)?;
        Ok(())
    }
}

/// The 6-axis F/T sensor at the TacTip's mount.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FtSensorConfig {
    /// Gaussian noise on each force axis, N (torques get this times 0.01 m).
    pub noise_std_n: f64,
    /// −3 dB bandwidth of its first-order low-pass, Hz.
    pub bandwidth_hz: f64,
    /// Measurement delay in camera frames (EWRC's T).
    pub delay_camera_frames: u32,
}

impl Default for FtSensorConfig {
    fn default() -> Self {
        Self { noise_std_n: 0.02, bandwidth_hz: 100.0, delay_camera_frames: 4 }
    }
}

impl FtSensorConfig {
    fn validate(&self, rates: &RatesConfig) -> Result<(), ConfigError> {
        check_range("ft.noise_std_n", self.noise_std_n, 0.0, 1.0)?;
        check_range("ft.bandwidth_hz", self.bandwidth_hz, 1.0, rates.physics_hz as f64 / 2.0)?;
        check_int("ft.delay_camera_frames", self.delay_camera_frames, 0, 32)?;
        Ok(())
    }
}

/// The TacTip's internal camera and its image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width N and height U, px (32–256).
    pub width_px: u32,
    pub height_px: u32,
    /// Gaussian sensor noise, in 8-bit grey levels.
    pub noise_std: f64,
    /// Brightness drop at the image corners, 0–1.
    pub vignetting: f64,
    /// Relative spread of the per-episode lighting (gain and tint), 0–0.5.
    pub lighting_variation: f64,
    /// This sensor unit's build: how its pins, lens, camera and LEDs differ from the design.
    pub unit: CameraUnitConfig,
    /// Slow drift of the LEDs within an episode.
    pub lighting_drift: LightingDriftConfig,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width_px: 64,
            height_px: 64,
            noise_std: 2.0,
            vignetting: 0.45,
            lighting_variation: 0.08,
            unit: CameraUnitConfig::default(),
            lighting_drift: LightingDriftConfig::default(),
        }
    }
}

impl CameraConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_int("camera.width_px", self.width_px, 32, 256)?;
        check_int("camera.height_px", self.height_px, 32, 256)?;
        check_range("camera.noise_std", self.noise_std, 0.0, 50.0)?;
        check_range("camera.vignetting", self.vignetting, 0.0, 1.0)?;
        check_range("camera.lighting_variation", self.lighting_variation, 0.0, 0.5)?;
        self.unit.validate()?;
        self.lighting_drift.validate()
    }
}

/// Normalised image radius (in rim radii) up to which the lens must stay monotone: past the
/// rim, with room for a shifted or rescaled unit.
pub const LENS_CHECK_RADIUS: f64 = 1.5;

/// One sensor unit's deviations from the nominal build, fixed for the unit's life. The default
/// is the nominal unit (every deviation zero): the image of cc7de32's camera. Domain
/// randomisation (`tactile_gym.config.DomainRandomization`) draws a new unit per reset.
///
/// Sources. TacTips are cast or dual-material 3D-printed (Ward-Cherrier et al. 2018, "The
/// TacTip family", Soft Robotics 5(2); Lepora 2021, "Soft biomimetic optical tactile sensing
/// with the TacTip: a review"), with an off-the-shelf USB webcam (LifeCam Cinema, ELP /
/// Arducam wide-angle) pushed into a printed mount and a ring of 6–8 SMD LEDs at the skin's
/// rim. None of these publications gives unit-to-unit tolerances, so every range below is an
/// assumption sized from those builds: printer and moulding tolerances of a few tenths of a
/// millimetre on a ~4 mm pin pitch, a webcam seated in its mount to about a millimetre and a
/// degree, the OpenCV Brown–Conrady radial terms k1, k2 of cheap webcam lenses, and a hand
/// soldered LED ring whose sides differ in brightness by some ten per cent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraUnitConfig {
    /// Largest offset of a pin from its moulded grid position, as a fraction of the pin pitch
    /// (each pin is offset uniformly within a disc of this radius, fixed per pin), 0–0.25.
    /// Only where the camera draws the pins moves; the contact physics keeps the design grid.
    pub pin_jitter_per_pitch: f64,
    /// Which unit's jitter pattern (any integer; the pattern is a hash of it and the pin index).
    pub pin_jitter_seed: u64,
    /// Focal length relative to the design lens, 0.8–1.25 (lens and sensor-chip tolerances,
    /// focus ring).
    pub focal_scale: f64,
    /// Principal point's offset from the image centre as a fraction of the image (width,
    /// height), each in ±0.1 (the sensor chip off the lens axis).
    pub principal_point_offset: [f64; 2],
    /// Camera tilt about the sensor x and y axes, rad, each in ±0.1 (the webcam seated askew).
    pub tilt_rad: [f64; 2],
    /// Camera position offset (x, y, z) from the dome axis, m: ±2 mm across, ±3 mm along it.
    pub offset_m: [f64; 3],
    /// Radial distortion on top of the wide-angle lens: the image radius ρ (in rim radii) maps
    /// to ρ (1 + k1 ρ² + k2 ρ⁴) (Brown–Conrady, as OpenCV calibrates webcams). k1 in ±0.3, k2
    /// in ±0.1, and the map must stay monotone up to `LENS_CHECK_RADIUS` rim radii.
    pub radial_k1: f64,
    pub radial_k2: f64,
    /// LED ring non-uniformity: the light falls as 1 + a · ρ · cos(φ − φ₀) over the dome (ρ
    /// in rim radii, capped at 1; φ the image azimuth), so one side is brighter; a in 0–0.5.
    pub led_nonuniformity: f64,
    /// φ₀: the azimuth of the brightest side, rad (0: +x, counter-clockwise), in ±2π.
    pub led_bright_side_rad: f64,
}

impl Default for CameraUnitConfig {
    fn default() -> Self {
        Self {
            pin_jitter_per_pitch: 0.0,
            pin_jitter_seed: 0,
            focal_scale: 1.0,
            principal_point_offset: [0.0; 2],
            tilt_rad: [0.0; 2],
            offset_m: [0.0; 3],
            radial_k1: 0.0,
            radial_k2: 0.0,
            led_nonuniformity: 0.0,
            led_bright_side_rad: 0.0,
        }
    }
}

impl CameraUnitConfig {
    /// True for the design unit (no deviation at all).
    pub fn is_nominal(&self) -> bool {
        *self == Self { pin_jitter_seed: self.pin_jitter_seed, ..Self::default() }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        check_range("camera.unit.pin_jitter_per_pitch", self.pin_jitter_per_pitch, 0.0, 0.25)?;
        check_range("camera.unit.focal_scale", self.focal_scale, 0.8, 1.25)?;
        for (i, &v) in self.principal_point_offset.iter().enumerate() {
            check_range(&format!("camera.unit.principal_point_offset[{i}]"), v, -0.1, 0.1)?;
        }
        for (i, &v) in self.tilt_rad.iter().enumerate() {
            check_range(&format!("camera.unit.tilt_rad[{i}]"), v, -0.1, 0.1)?;
        }
        for (i, &v) in self.offset_m.iter().enumerate() {
            let limit = if i == 2 { 3.0e-3 } else { 2.0e-3 };
            check_range(&format!("camera.unit.offset_m[{i}]"), v, -limit, limit)?;
        }
        check_range("camera.unit.radial_k1", self.radial_k1, -0.3, 0.3)?;
        check_range("camera.unit.radial_k2", self.radial_k2, -0.1, 0.1)?;
        let slope = min_lens_slope(self.radial_k1, self.radial_k2);
        if slope <= 0.05 {
            return Err(ConfigError::new(
                "camera.unit.radial_k1",
                format!(
                    "{} with radial_k2 = {} folds the lens back within {LENS_CHECK_RADIUS} rim \
                     radii (slope {slope:.3}; it must stay above 0.05)",
                    self.radial_k1, self.radial_k2
                ),
            ));
        }
        check_range("camera.unit.led_nonuniformity", self.led_nonuniformity, 0.0, 0.5)?;
        let turn = 2.0 * std::f64::consts::PI;
        check_range("camera.unit.led_bright_side_rad", self.led_bright_side_rad, -turn, turn)?;
        Ok(())
    }
}

/// Smallest slope d(ρ(1 + k1 ρ² + k2 ρ⁴))/dρ = 1 + 3 k1 u + 5 k2 u² over u = ρ² in
/// [0, LENS_CHECK_RADIUS²]: a quadratic in u, so its ends and its vertex suffice.
pub fn min_lens_slope(k1: f64, k2: f64) -> f64 {
    let slope = |u: f64| 1.0 + 3.0 * k1 * u + 5.0 * k2 * u * u;
    let top = LENS_CHECK_RADIUS * LENS_CHECK_RADIUS;
    let mut lowest = slope(0.0).min(slope(top));
    if k2 > 0.0 {
        let vertex = -3.0 * k1 / (10.0 * k2);
        if vertex > 0.0 && vertex < top {
            lowest = lowest.min(slope(vertex));
        }
    }
    lowest
}

/// A slow, bounded random walk of the LEDs' brightness and colour within an episode (an
/// Ornstein–Uhlenbeck process per factor, clamped at ±3 std), drawn from the camera's own
/// random stream so the F/T side never sees it. It starts at the nominal lighting each reset.
///
/// Source: assumption. White LEDs lose luminous flux as their junction warms (datasheets give
/// a fraction of a per cent per kelvin) and their phosphor's colour shifts with it; a sensor
/// warming by a few kelvin over minutes of sliding drifts by a few per cent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightingDriftConfig {
    /// Stationary std of the relative brightness drift, 0–0.3 (default 0.02).
    pub gain_std: f64,
    /// Stationary std of each colour channel's relative drift, 0–0.2 (default 0.01).
    pub tint_std: f64,
    /// Correlation time of the walk, s, 1–3600 (default 30 s: minutes-scale warming).
    pub time_s: f64,
}

/// Off by default (`tactip-v1`); [`LightingDriftConfig::tactip_v2`] is the drift.
impl Default for LightingDriftConfig {
    fn default() -> Self {
        Self { gain_std: 0.0, tint_std: 0.0, ..Self::tactip_v2() }
    }
}

impl LightingDriftConfig {
    /// The `tactip-v2` LED drift (docs/camera.md).
    pub fn tactip_v2() -> Self {
        Self { gain_std: 0.02, tint_std: 0.01, time_s: 30.0 }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        check_range("camera.lighting_drift.gain_std", self.gain_std, 0.0, 0.3)?;
        check_range("camera.lighting_drift.tint_std", self.tint_std, 0.0, 0.2)?;
        check_range("camera.lighting_drift.time_s", self.time_s, 1.0, 3600.0)?;
        Ok(())
    }
}

/// Clock rates. Control and camera ticks fall on physics ticks, and camera frames on control steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RatesConfig {
    pub physics_hz: u32,
    pub control_hz: u32,
    pub camera_hz: u32,
}

impl Default for RatesConfig {
    fn default() -> Self {
        Self { physics_hz: 1000, control_hz: 200, camera_hz: 50 }
    }
}

impl RatesConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_int("rates.physics_hz", self.physics_hz, 100, 20_000)?;
        check_int("rates.control_hz", self.control_hz, 10, self.physics_hz)?;
        check_int("rates.camera_hz", self.camera_hz, 1, self.control_hz)?;
        if !self.physics_hz.is_multiple_of(self.control_hz) {
            return Err(ConfigError::new(
                "rates.control_hz",
                format!("{} must divide rates.physics_hz = {}", self.control_hz, self.physics_hz),
            ));
        }
        if !self.control_hz.is_multiple_of(self.camera_hz) {
            return Err(ConfigError::new(
                "rates.camera_hz",
                format!("{} must divide rates.control_hz = {}", self.camera_hz, self.control_hz),
            ));
        }
        Ok(())
    }

    /// Physics ticks per control step.
    pub fn ticks_per_step(&self) -> u32 {
        self.physics_hz / self.control_hz
    }
    /// Control steps per camera frame.
    pub fn steps_per_frame(&self) -> u32 {
        self.control_hz / self.camera_hz
    }
    pub fn physics_dt(&self) -> f64 {
        1.0 / self.physics_hz as f64
    }
    pub fn control_dt(&self) -> f64 {
        1.0 / self.control_hz as f64
    }
}

/// The whole bench: one of each component.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    pub plate: PlateConfig,
    pub nuts: NutsConfig,
    pub trajectory: TrajectoryConfig,
    pub tactip: TactipConfig,
    pub robot: RobotConfig,
    pub ft: FtSensorConfig,
    pub camera: CameraConfig,
    pub rates: RatesConfig,
}

/// The named sensor builds [`SceneConfig::with_sensor`] knows.
pub const SENSOR_PRESETS: [&str; 3] = ["tactip-v1", "tactip-v2", "tactip-v3"];

/// The fast visible term of the `tactip-v1` and `tactip-v2` skins, s (`TactipConfig::skin_lag_s`).
const FAST_SKIN_LAG_S: f64 = 0.03;
/// The `tactip-v3` skin's fast visible term, s: `tactip-v2` with its dominant Prony term (share
/// 0.52) at the low end of published silicone-gel relaxation times (0.1–10 s,
/// docs/skin_memory.md) instead of below it; the build on which a single frame loses the force
/// at speed and a short stack does not (docs/results/sensor_memory.md).
const TACTIP_V3_SKIN_LAG_S: f64 = 0.1;

impl SceneConfig {
    /// This config with the visible side of sensor build `name`: `tactip-v1` (the default, the
    /// skin and camera the shipped FFPM was trained on), `tactip-v2` (skin memory, gel and LED
    /// drift on) or `tactip-v3` (v2 with a slower fast visible term). Only what the camera
    /// sees changes; the force and the F/T never do.
    pub fn with_sensor(mut self, name: &str) -> Result<Self, ConfigError> {
        let (memory, lag) = match name {
            "tactip-v1" => (false, FAST_SKIN_LAG_S),
            "tactip-v2" => (true, FAST_SKIN_LAG_S),
            "tactip-v3" => (true, TACTIP_V3_SKIN_LAG_S),
            _ => {
                return Err(ConfigError::new(
                    "sensor",
                    format!("unknown sensor build {name:?}; expected one of {SENSOR_PRESETS:?}"),
                ))
            }
        };
        let tactip = &mut self.tactip;
        tactip.skin_lag_s = lag;
        (tactip.skin_memory, tactip.drift, self.camera.lighting_drift) = if memory {
            (
                SkinMemoryConfig::tactip_v2(),
                GelDriftConfig::tactip_v2(),
                LightingDriftConfig::tactip_v2(),
            )
        } else {
            Default::default()
        };
        Ok(self)
    }

    /// Checks every field; the error names the first bad one and its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.plate.validate()?;
        self.nuts.validate(&self.plate)?;
        self.trajectory.validate(&self.plate)?;
        self.tactip.validate()?;
        self.robot.validate()?;
        self.rates.validate()?;
        self.ft.validate(&self.rates)?;
        self.camera.validate()?;
        Ok(())
    }

    /// Parses a JSON config (missing fields take their defaults) and validates it.
    pub fn from_json(text: &str) -> Result<Self, EnvError> {
        let cfg: SceneConfig =
            serde_json::from_str(text).map_err(|e| ConfigError::new("config", e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}
