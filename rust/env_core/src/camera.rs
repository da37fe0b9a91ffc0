//! The TacTip's internal camera: renders the pins on the inner skin as a uint8 RGB image (CHW).
//!
//! Geometry (sensor frame, metres): the dome's apex at the origin, its centre at (0, 0, R), z up
//! into the sensor. The pins sit on the inner skin, a sphere of radius R − [`SKIN_THICKNESS_M`]
//! about the centre. The camera sits on the axis at z = R + 0.75 R (15 mm above the centre for
//! the 20 mm dome) and looks down −z through a wide-angle lens.
//!
//! Image orientation: column index grows with sensor +x; row index grows with sensor **−y**
//! (row 0 is the +y side), i.e. the image is the sensor seen from the camera, as a map with x to
//! the right and y up. Channels are R, G, B.

use rand::Rng;
use rand_distr::StandardNormal;

use crate::config::{CameraConfig, PinLayout};
use crate::error::Result;
use crate::memory;

/// Thickness of the elastomer skin between the contact surface and the pin tips, m.
pub const SKIN_THICKNESS_M: f64 = 0.0015;
/// Polar angle (from the apex) reached by the corners of the outermost hexagonal ring, rad.
const OUTER_RING_POLAR_RAD: f64 = 72.0 * std::f64::consts::PI / 180.0;
/// Camera height above the dome centre, as a fraction of the dome radius.
const CAMERA_HEIGHT_PER_RADIUS: f64 = 0.75;
/// The dome's rim (the inner skin's equator) is drawn at this fraction of half the shorter side.
const RIM_FILL: f64 = 0.95;
/// Pin tip radius as a fraction of the pin pitch on the skin (real TacTips: dots about half as
/// wide as their spacing).
const PIN_RADIUS_PER_PITCH: f64 = 0.32;
/// Relative brightening of a pin per metre it is pushed in towards the dome centre (closer to
/// the LEDs and the camera): +10 % per mm.
const INDENT_BRIGHTNESS_PER_M: f64 = 100.0;

// Grey levels before lighting and vignetting.
const PIN_LEVEL: f32 = 225.0;
const SKIN_LEVEL: f32 = 24.0;
/// Extra skin brightness at the rim, where the LED ring sits.
const SKIN_RIM_GLOW: f32 = 16.0;
const OUTSIDE_LEVEL: f32 = 6.0;
/// Widest pin footprint drawn, px (a pin pushed right up to the lens at 256 px).
const MAX_BOX_PX: usize = 48;
/// Colour of the white pins and of the black skin under the LEDs (slightly warm / slightly cool).
const PIN_COLOUR: [f32; 3] = [1.0, 0.98, 0.94];
const SKIN_COLOUR: [f32; 3] = [0.85, 0.95, 1.0];

/// Rest positions of the pins on the inner skin, in the sensor frame (m): the dome's apex at the
/// origin, its centre at (0, 0, R), z pointing up into the sensor, towards the camera.
///
/// The pins form a hexagonal grid (rows along x, a corner of each ring on +x), mapped onto the
/// inner sphere with the grid radius proportional to the polar angle, so the pins are evenly
/// spaced over the skin as moulded. Order: centre pin, then ring by ring, counter-clockwise from +x.
pub fn pin_rest_positions(layout: PinLayout, dome_radius_m: f64) -> Vec<[f64; 3]> {
    let n = layout.rings() as i32;
    let inner = dome_radius_m - SKIN_THICKNESS_M;
    // Axial hex directions, counter-clockwise starting from +x.
    const DIRS: [(i32, i32); 6] = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)];
    let mut axial = vec![(0, 0)];
    for k in 1..=n {
        let (mut q, mut r) = (k, 0);
        // Walking direction i+2 from corner i traverses edge i of the ring.
        for side in 0..6 {
            let (dq, dr) = DIRS[(side + 2) % 6];
            for _ in 0..k {
                axial.push((q, r));
                q += dq;
                r += dr;
            }
        }
    }
    axial
        .into_iter()
        .map(|(q, r)| {
            let x = f64::from(q) + 0.5 * f64::from(r);
            let y = 0.5 * 3f64.sqrt() * f64::from(r);
            let theta = OUTER_RING_POLAR_RAD * x.hypot(y) / f64::from(n);
            let phi = y.atan2(x);
            [
                inner * theta.sin() * phi.cos(),
                inner * theta.sin() * phi.sin(),
                dome_radius_m - inner * theta.cos(),
            ]
        })
        .collect()
}

/// Radius of one pin tip, m: a fixed fraction of the pin pitch on the skin.
pub fn pin_radius_m(layout: PinLayout, dome_radius_m: f64) -> f64 {
    let pitch = (dome_radius_m - SKIN_THICKNESS_M) * OUTER_RING_POLAR_RAD / layout.rings() as f64;
    PIN_RADIUS_PER_PITCH * pitch
}

/// One episode's lighting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// Overall brightness factor (1 = nominal).
    pub gain: f64,
    /// Per-channel (R, G, B) colour factor.
    pub tint: [f64; 3],
    /// Centre of the vignetting falloff, px (column, row); nominally the image centre.
    pub centre_px: [f64; 2],
}

/// Where a point lands in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Column, px (pixel centres at j + 0.5).
    pub col: f64,
    /// Row, px (pixel centres at i + 0.5).
    pub row: f64,
    /// Image pixels per radian of view angle here (geometric mean of radial and tangential).
    pub px_per_rad: f64,
    /// Distance from the camera, m.
    pub distance_m: f64,
}

/// Renders frames; holds the per-episode lighting and the scratch buffers (no allocation per frame).
#[derive(Debug, Clone)]
pub struct TactileCamera {
    cfg: CameraConfig,
    width: usize,
    height: usize,
    dome_centre_z: f64,
    inner_radius: f64,
    camera_z: f64,
    pin_radius: f64,
    /// Lens constant: image radius = focal_px · sin(view angle).
    focal_px: f64,
    rim_radius_px: f64,
    lighting: Lighting,
    /// Per channel, the skin/outside background after lighting (3·H·W).
    background: Vec<f32>,
    /// Per channel, the grey level of a fully covered, nominally lit pin pixel (3·H·W).
    pin_level: Vec<f32>,
    /// Per pixel, the brightest pin coverage of this frame (H·W).
    coverage: Vec<f32>,
    /// Per channel and pixel, this frame's raw noise (sum of four nibbles, 3·H·W).
    noise: Vec<u16>,
}

/// What the camera's buffers are called in an out-of-memory error.
const WHAT: &str = "the camera's frame buffers";

impl TactileCamera {
    /// Fails only when the frame buffers (sized by `width_px` × `height_px`) cannot be allocated.
    pub fn new(cfg: &CameraConfig, dome_radius_m: f64, layout: PinLayout) -> Result<Self> {
        let (width, height) = (cfg.width_px as usize, cfg.height_px as usize);
        let inner_radius = dome_radius_m - SKIN_THICKNESS_M;
        let height_above_centre = CAMERA_HEIGHT_PER_RADIUS * dome_radius_m;
        // The rim is the inner skin's equator; fit it into the shorter side.
        let rim_angle = inner_radius.atan2(height_above_centre);
        let rim_radius_px = RIM_FILL * 0.5 * width.min(height) as f64;
        let n = width * height;
        let mut cam = Self {
            cfg: cfg.clone(),
            width,
            height,
            dome_centre_z: dome_radius_m,
            inner_radius,
            camera_z: dome_radius_m + height_above_centre,
            pin_radius: pin_radius_m(layout, dome_radius_m),
            focal_px: rim_radius_px / rim_angle.sin(),
            rim_radius_px,
            lighting: Lighting {
                gain: 1.0,
                tint: [1.0; 3],
                centre_px: [0.5 * width as f64, 0.5 * height as f64],
            },
            background: memory::filled(WHAT, 3 * n, 0.0)?,
            pin_level: memory::filled(WHAT, 3 * n, 0.0)?,
            coverage: memory::filled(WHAT, n, 0.0)?,
            // A multiple of 4 for the four-samples-per-hash loop.
            noise: memory::filled(WHAT, (3 * n).next_multiple_of(4), 0)?,
        };
        cam.apply_lighting();
        Ok(cam)
    }

    /// Bytes in one frame: 3 × height × width.
    pub fn frame_len(&self) -> usize {
        3 * self.width * self.height
    }

    pub fn lighting(&self) -> Lighting {
        self.lighting
    }

    /// Radius of the dome's rim circle in the image, px (centred on the image).
    pub fn rim_radius_px(&self) -> f64 {
        self.rim_radius_px
    }

    /// Sets the lighting directly (tests, replay); `new_episode` draws it at random.
    pub fn set_lighting(&mut self, lighting: Lighting) {
        self.lighting = lighting;
        self.apply_lighting();
    }

    /// Draws this episode's lighting (gain, tint, vignetting centre) from `rng`.
    ///
    /// Always draws six normals, whatever the spread, so that the rng stream downstream does not
    /// depend on the config.
    pub fn new_episode<R: Rng>(&mut self, rng: &mut R) {
        let spread = self.cfg.lighting_variation;
        let mut normal = || rng.sample::<f64, _>(StandardNormal).clamp(-3.0, 3.0);
        let gain = (1.0 + spread * normal()).max(0.3);
        let tint = [
            1.0 + 0.5 * spread * normal(),
            1.0 + 0.5 * spread * normal(),
            1.0 + 0.5 * spread * normal(),
        ];
        // The LEDs are not exactly centred: shift the falloff (3σ: 0.1 rim radius at spread 0.08).
        let shift = 0.4 * spread * self.rim_radius_px;
        let centre_px = [
            0.5 * self.width as f64 + shift * normal(),
            0.5 * self.height as f64 + shift * normal(),
        ];
        self.set_lighting(Lighting { gain, tint, centre_px });
    }

    /// Where a sensor-frame point appears, or `None` if it is not in front of the camera.
    ///
    /// A pinhole ray from the camera, then a wide-angle lens (image radius ∝ sin of the view
    /// angle): a bare pinhole this close to the dome would stretch the flank pins apart, while a
    /// real TacTip image shows them slightly crowded towards the rim.
    pub fn project(&self, p: [f64; 3]) -> Option<Projection> {
        let depth = self.camera_z - p[2];
        if depth <= 1e-6 {
            return None;
        }
        let lateral = (p[0] * p[0] + p[1] * p[1]).sqrt();
        let distance_m = (depth * depth + lateral * lateral).sqrt();
        let (sin_a, cos_a) = (lateral / distance_m, depth / distance_m);
        let radius_px = self.focal_px * sin_a;
        let (ux, uy) = if lateral > 0.0 { (p[0] / lateral, p[1] / lateral) } else { (0.0, 0.0) };
        Some(Projection {
            col: 0.5 * self.width as f64 + radius_px * ux,
            row: 0.5 * self.height as f64 - radius_px * uy,
            // This lens maps a small angle to f·cos α px radially and f px tangentially; the
            // geometric mean keeps a disc's area.
            px_per_rad: self.focal_px * cos_a.sqrt(),
            distance_m,
        })
    }

    /// Renders pins at `pins_m` (sensor frame, displaced) into `out` (CHW, len = frame_len()).
    ///
    /// Draws exactly one `u64` from `rng` per frame (the noise seed), whatever the resolution.
    pub fn render<R: Rng>(&mut self, pins_m: &[[f64; 3]], rng: &mut R, out: &mut [u8]) {
        assert_eq!(out.len(), self.frame_len(), "camera frame buffer has the wrong length");
        let seed: u64 = rng.random();
        self.splat_pins(pins_m);
        self.compose(seed, out);
    }

    /// Fills `coverage` with each pixel's brightest pin (anti-aliased disc × pin brightness).
    fn splat_pins(&mut self, pins_m: &[[f64; 3]]) {
        self.coverage.fill(0.0);
        let (w, h) = (self.width as i64, self.height as i64);
        // Lens blur: the discs' soft edge is a pixel wide up to 128 px, wider beyond.
        let blur = (self.width.min(self.height) as f32 / 128.0).max(1.0);
        for (index, &p) in pins_m.iter().enumerate() {
            let Some(proj) = self.project(p) else {
                continue;
            };
            // The pin's tip faces the dome centre; seen obliquely its area shrinks by cos ψ.
            let to_centre = [-p[0], -p[1], self.dome_centre_z - p[2]];
            let centre_dist =
                (to_centre[0].powi(2) + to_centre[1].powi(2) + to_centre[2].powi(2)).sqrt();
            let to_cam = [-p[0], -p[1], self.camera_z - p[2]];
            let cos_psi = if centre_dist > 1e-9 {
                ((to_centre[0] * to_cam[0] + to_centre[1] * to_cam[1] + to_centre[2] * to_cam[2])
                    / (centre_dist * proj.distance_m))
                    .clamp(0.2, 1.0)
            } else {
                1.0
            };
            let radius = (proj.px_per_rad * self.pin_radius / proj.distance_m * cos_psi.sqrt())
                .clamp(0.6, (MAX_BOX_PX / 2 - 2) as f64);
            // Moulded pins differ a little in whiteness: a fixed ±6 % per pin index, no rng.
            let whiteness = 1.0 + 0.06 * (hash_unit(index as u64) * 2.0 - 1.0);
            let brightness = whiteness
                * (1.0 + INDENT_BRIGHTNESS_PER_M * (self.inner_radius - centre_dist))
                    .clamp(0.6, 1.6);
            let (u, v, r, b) = (proj.col as f32, proj.row as f32, radius as f32, brightness as f32);
            // Pixels whose centres lie within reach: x + ½ ∈ [col − reach, col + reach]. `as`
            // truncates (no libm floor/ceil); where that differs from floor it only widens the box.
            let reach = radius + 0.5 * f64::from(blur);
            let x0 = (proj.col - reach - 0.5).max(0.0) as i64;
            let x1 = ((proj.col + reach - 0.5) as i64).min(w - 1).min(x0 + MAX_BOX_PX as i64 - 1);
            let y0 = (proj.row - reach - 0.5).max(0.0) as i64;
            let y1 = ((proj.row + reach - 0.5) as i64).min(h - 1);
            if x1 < x0 || y1 < y0 {
                continue;
            }
            let (x0, x1, y0, y1) = (x0 as usize, x1 as usize, y0 as usize, y1 as usize);
            // Squared column offsets once per pin, so each row is a straight, vectorisable loop.
            let mut dx2 = [0.0f32; MAX_BOX_PX];
            for (k, d) in dx2[..=x1 - x0].iter_mut().enumerate() {
                let dx = (x0 + k) as f32 + 0.5 - u;
                *d = dx * dx;
            }
            let (edge_r, inv_blur, inv_r2, dome) =
                (r + 0.5 * blur, 1.0 / blur, 1.0 / (r * r), 0.25 * b);
            for y in y0..=y1 {
                let dy = y as f32 + 0.5 - v;
                let dy2 = dy * dy;
                let row = &mut self.coverage[y * self.width + x0..=y * self.width + x1];
                for (c, &dx2) in row.iter_mut().zip(&dx2) {
                    let d2 = dx2 + dy2;
                    // Coverage ramps over `blur` pixels across the edge; the domed tip is brighter
                    // in the middle.
                    let edge = ((edge_r - d2.sqrt()) * inv_blur).clamp(0.0, 1.0);
                    let value = edge * (b - dome * (d2 * inv_r2).min(1.0));
                    *c = c.max(value);
                }
            }
        }
    }

    /// Background + pins × lighting + noise, quantised to CHW bytes.
    ///
    /// Noise: a counter-based wyrand hash of (seed, index) gives one u64 per four samples; each
    /// sample is the sum of four uniform 4-bit nibbles (Irwin–Hall, std √85, bounded at ±3.3σ,
    /// steps of 0.11σ): close to Gaussian, and far cheaper than a normal from a general rng.
    fn compose(&mut self, seed: u64, out: &mut [u8]) {
        const NIBBLES: u64 = 0x0F0F_0F0F_0F0F_0F0F;
        const LOW_BYTES: u64 = 0x00FF_00FF_00FF_00FF;
        let mut state = seed;
        for chunk in self.noise.chunks_exact_mut(4) {
            state = state.wrapping_add(0xA076_1D64_78BD_642F);
            let t = u128::from(state) * u128::from(state ^ 0xE703_7ED1_A0B4_28DB);
            let z = (t >> 64) as u64 ^ t as u64;
            // SWAR: sum nibble pairs into bytes, then byte pairs into 16-bit lanes (0..=60 each).
            let bytes = (z & NIBBLES) + ((z >> 4) & NIBBLES);
            let lanes = (bytes & LOW_BYTES) + ((bytes >> 8) & LOW_BYTES);
            for (k, s) in chunk.iter_mut().enumerate() {
                *s = (lanes >> (16 * k)) as u16;
            }
        }
        let scale = (self.cfg.noise_std / 85f64.sqrt()) as f32;
        // The nibble sum's mean is 30.
        let offset = -30.0 * scale;
        let n = self.width * self.height;
        for c in 0..3 {
            let planes =
                self.background[c * n..(c + 1) * n].iter().zip(&self.pin_level[c * n..(c + 1) * n]);
            let pixels = self.coverage.iter().zip(&self.noise[c * n..(c + 1) * n]);
            for ((o, (&bg, &pin)), (&cov, &noise)) in
                out[c * n..(c + 1) * n].iter_mut().zip(planes).zip(pixels)
            {
                let v = (bg + pin * cov + f32::from(noise) * scale + offset).clamp(0.0, 255.0);
                // Adding 2^23 rounds to the nearest integer into the low mantissa bits: a bit cast
                // that vectorises, where a saturating float-to-int `as` does not.
                *o = (v + 8_388_608.0).to_bits() as u8;
            }
        }
    }

    /// Bakes lighting, vignetting and the rim into the per-pixel background and pin levels.
    fn apply_lighting(&mut self) {
        let (w, h) = (self.width, self.height);
        let n = w * h;
        let (cx, cy) = (0.5 * w as f64, 0.5 * h as f64);
        let corner2 = cx * cx + cy * cy;
        let [lx, ly] = self.lighting.centre_px;
        // Soft rim edge of about a pixel, wider at high resolution (lens blur).
        let edge = 1.0 + 0.01 * w.min(h) as f64;
        for y in 0..h {
            for x in 0..w {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let i = y * w + x;
                let vignette = (1.0
                    - self.cfg.vignetting * ((px - lx).powi(2) + (py - ly).powi(2)) / corner2)
                    .max(0.0);
                let rho = (px - cx).hypot(py - cy) / self.rim_radius_px;
                let inside = (0.5 - (rho - 1.0) * self.rim_radius_px / edge).clamp(0.0, 1.0);
                let skin = SKIN_LEVEL + SKIN_RIM_GLOW * rho.min(1.0).powi(4) as f32;
                let bg = inside as f32 * skin + (1.0 - inside as f32) * OUTSIDE_LEVEL;
                for c in 0..3 {
                    let light = (self.lighting.gain * self.lighting.tint[c] * vignette) as f32;
                    self.background[c * n + i] = light * bg * SKIN_COLOUR[c];
                    self.pin_level[c * n + i] = light * PIN_LEVEL * PIN_COLOUR[c];
                }
            }
        }
    }
}

/// A fixed pseudo-random number in [0, 1) for `key` (SplitMix64 finaliser).
fn hash_unit(key: u64) -> f64 {
    let mut z = key.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) as f64 / 2f64.powi(64)
}
