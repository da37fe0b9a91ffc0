//! The rough, porous plate: seeded heights, the rapier heightfield collider built from them, and
//! fast exact surface queries on that collider's own triangles.
//!
//! World frame: z up, the plate's mean top surface at z = 0. Parry's heightfields are y-up, so
//! the collider is rotated +90° about x: local (x, y, z) = world (x, z, −y). The surface query
//! below reads the collider's heights and triangulation directly (the same piecewise-linear
//! surface a parry ray cast hits, tested against `cast_ray`), because a parry ray cast per
//! contact point per physics tick costs ~90 ns and a triangle lookup ~10 ns. Each triangle's
//! normal length (a square root and a divide) is computed once, with the plate, into a table:
//! a query is then a few loads and multiplies, with no branch on where it was last.
//!
//! A plate is read-only once built, so envs with the same plate config and surface seed share
//! one heightfield (`Plate::shared`; 2.2 MB at the default 0.5 mm cells), and the rapier collider
//! shares it too.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rapier3d_f64::parry::shape::{HeightField, Shape};
use rapier3d_f64::parry::utils::Array2;
use rapier3d_f64::prelude::*;

use crate::config::PlateConfig;
use crate::error::Result;
use crate::memory::{self, SharedCache};

/// Height and upward unit normal of the plate's surface at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    pub height_m: f64,
    pub normal: [f64; 3],
}

/// Cells per side of the tiles whose highest vertex bounds the surface locally.
const TILE_CELLS: usize = 4;

/// What every plate of one config and seed shares: the heightfield, and bounds on it.
#[derive(Debug)]
struct Surface {
    field: Arc<HeightField>,
    /// Largest height anywhere on the plate, m: contact points above it cannot touch it.
    max_height_m: f64,
    /// Highest vertex of each tile of `TILE_CELLS` × `TILE_CELLS` cells (edges included), tile
    /// (ti, tj) (along local z and x) at ti + tj · tiles[0]; 1/16 of the heights' memory.
    tile_max: Vec<f64>,
    tiles: [usize; 2],
    /// Per triangle (by `Located::key`), 1 / |(−∂h/∂x, 1, −∂h/∂z)|: what makes its normal unit.
    inv_normal_len: Vec<f64>,
}

impl Surface {
    fn new(field: HeightField) -> Result<Self> {
        let h = field.heights();
        let (nrows, ncols) = (h.nrows(), h.ncols());
        let d = h.data();
        let max_height_m = d.iter().copied().fold(f64::MIN, f64::max);
        let tiles = [(nrows - 1).div_ceil(TILE_CELLS), (ncols - 1).div_ceil(TILE_CELLS)];
        let mut tile_max =
            memory::filled("the plate's tile bounds", tiles[0] * tiles[1], f64::MIN)?;
        for tj in 0..tiles[1] {
            for ti in 0..tiles[0] {
                let mut m = f64::MIN;
                for j in tj * TILE_CELLS..=((tj + 1) * TILE_CELLS).min(ncols - 1) {
                    let col = &d[j * nrows..(j + 1) * nrows];
                    for &v in &col[ti * TILE_CELLS..=((ti + 1) * TILE_CELLS).min(nrows - 1)] {
                        m = m.max(v);
                    }
                }
                tile_max[ti + tj * tiles[0]] = m;
            }
        }
        let cells_per_m = cells_per_m(&field);
        let mut inv_normal_len =
            memory::filled("the plate's triangle normals", 2 * nrows * ncols, 0.0)?;
        for j in 0..ncols - 1 {
            for i in 0..nrows - 1 {
                for upper in [false, true] {
                    let key = 2 * (i + j * nrows) + usize::from(upper);
                    let (_, sx, sz) = plane(d, nrows, key);
                    inv_normal_len[key] = inv_normal_len_of(sx, sz, cells_per_m);
                }
            }
        }
        Ok(Self { field: Arc::new(field), max_height_m, tile_max, tiles, inv_normal_len })
    }
}

/// Cells per metre along the heightfield's local x and z (parry's own quantisation).
fn cells_per_m(field: &HeightField) -> [f64; 2] {
    let h = field.heights();
    [(h.ncols() - 1) as f64 / field.scale().x, (h.nrows() - 1) as f64 / field.scale().z]
}

/// The plane of triangle `key` (see `Plate::locate`) over its cell: height = base + u · sx + v · sz,
/// from the column-major heights `d` with `nrows` rows. Lower triangle (p00, p10, p01):
/// sx = y01 − y00, sz = y10 − y00, base = y00; upper (p10, p11, p01): sx = y11 − y10,
/// sz = y11 − y01, base = y11 − sx − sz. Which heights to load is picked by index, not by a
/// branch: which triangle a point is over is a coin flip a branch predictor cannot learn.
#[inline(always)]
fn plane(d: &[f64], nrows: usize, key: usize) -> (f64, f64, f64) {
    let (k, up) = (key / 2, key % 2);
    // i + 1 < nrows and j + 1 < ncols hold (`locate` clamps to the last cell).
    let (a, b) = (d[k + nrows + up], d[k + up]); // y01, y00 (lower) or y11, y10 (upper)
    let (c, e) = (d[k + up * nrows + 1], d[k + up * nrows]); // y10, y00 or y11, y01
    let (sx, sz) = (a - b, c - e);
    let base = if up == 1 { a - sx - sz } else { e };
    (base, sx, sz)
}

/// 1 / |(−∂h/∂x, 1, −∂h/∂z)| for a plane with cell slopes `sx`, `sz`.
fn inv_normal_len_of(sx: f64, sz: f64, cells_per_m: [f64; 2]) -> f64 {
    let (nx, nz_local) = (-sx * cells_per_m[0], -sz * cells_per_m[1]);
    1.0 / (nx * nx + 1.0 + nz_local * nz_local).sqrt()
}

/// The plate's geometry: its heightfield collider shape plus the pose mapping world to local.
/// Cloning shares the heightfield.
#[derive(Debug, Clone)]
pub struct Plate {
    field: Arc<HeightField>,
    surface: Arc<Surface>,
    /// Half the heightfield's extent along local x and z (world x and −y), m.
    half_extent_m: [f64; 2],
    /// Cells per metre along x and y, and cell counts: parry's own quantisation, precomputed.
    cells_per_m: [f64; 2],
    cells: [usize; 2],
    cells_f: [f64; 2],
}

/// The rotation that turns the y-up heightfield into the z-up world (+90° about x).
pub fn plate_rotation() -> Vector {
    Vector::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0)
}

/// What identifies a generated plate: every config number's bits and the surface seed.
type PlateKey = [u64; 9];

fn plate_key(cfg: &PlateConfig, seed: u64) -> PlateKey {
    [
        cfg.length_m.to_bits(),
        cfg.width_m.to_bits(),
        cfg.cell_m.to_bits(),
        cfg.roughness_rms_m.to_bits(),
        cfg.roughness_correlation_m.to_bits(),
        cfg.pore_density_per_m2.to_bits(),
        cfg.pore_radius_m.to_bits(),
        cfg.pore_depth_m.to_bits(),
        seed,
    ]
}

/// Heightfields alive somewhere in the process, by config and seed.
static PLATES: SharedCache<PlateKey, Surface> = SharedCache::new();

impl Plate {
    /// The plate of `cfg` with surface seed `seed`: the one already built in this process if
    /// any env still holds it (bit for bit what `generate` would make), else a new one.
    pub fn shared(cfg: &PlateConfig, seed: u64) -> Result<Self> {
        let surface = PLATES.get_or_try_build(plate_key(cfg, seed), || {
            Self::generate(cfg, &mut ChaCha8Rng::seed_from_u64(seed)).map(|p| p.surface)
        })?;
        Ok(Self::from_surface(cfg, surface))
    }

    /// Heightfield vertices along local z (= −y) and x.
    fn vertices(cfg: &PlateConfig) -> (usize, usize) {
        let nrows = (cfg.width_m / cfg.cell_m).round() as usize + 1;
        let ncols = (cfg.length_m / cfg.cell_m).round() as usize + 1;
        (nrows, ncols)
    }

    /// Bytes a plate of `cfg` holds once built (heights, parry's cell flags, tile bounds).
    pub fn bytes(cfg: &PlateConfig) -> usize {
        let (nrows, ncols) = Self::vertices(cfg);
        // Heights and flags, tile bounds (1/16), triangle normal lengths (2 per vertex).
        nrows * ncols * (size_of::<f64>() + 1) + nrows * ncols * size_of::<f64>() * (1 + 32) / 16
    }

    /// Builds the heights (roughness + pores) from `rng` and the heightfield from them.
    pub fn generate<R: Rng>(cfg: &PlateConfig, rng: &mut R) -> Result<Self> {
        let (nrows, ncols) = Self::vertices(cfg);
        let mut heights = roughness(nrows, ncols, cfg, rng)?;
        add_pores(&mut heights, nrows, ncols, cfg, rng);
        // Parry adds one status byte per cell; checked here, where failing is still an error.
        memory::check_headroom("the plate heightfield", nrows * ncols)?;
        // Array2 is column-major: index i + j * nrows.
        let field = HeightField::new(
            Array2::new(nrows, ncols, heights),
            Vector::new(cfg.length_m, 1.0, cfg.width_m),
        );
        Ok(Self::from_surface(cfg, Arc::new(Surface::new(field)?)))
    }

    fn from_surface(cfg: &PlateConfig, surface: Arc<Surface>) -> Self {
        let field = surface.field.clone();
        let h = field.heights();
        let cells = [h.ncols() - 1, h.nrows() - 1];
        let cells_per_m = cells_per_m(&field);
        debug_assert_eq!(
            cells_per_m,
            [cells[0] as f64 / cfg.length_m, cells[1] as f64 / cfg.width_m]
        );
        let half_extent_m = [0.5 * field.scale().x, 0.5 * field.scale().z];
        let cells_f = [cells[0] as f64, cells[1] as f64];
        Self { field, surface, half_extent_m, cells_per_m, cells, cells_f }
    }

    pub fn shape(&self) -> &HeightField {
        &self.field
    }

    /// Whether `other` holds this very heightfield (not a copy).
    pub fn shares_heights_with(&self, other: &Plate) -> bool {
        Arc::ptr_eq(&self.field, &other.field)
    }

    /// A collider for the plate body, in the world's z-up frame (sharing this heightfield).
    pub fn collider(&self) -> Collider {
        let shape: Arc<dyn Shape> = self.field.clone();
        ColliderBuilder::new(SharedShape(shape)).rotation(plate_rotation()).build()
    }

    pub fn max_height_m(&self) -> f64 {
        self.surface.max_height_m
    }

    /// A bound on the surface's height over the square of half-width `radius` around (x, y),
    /// from the tiles it overlaps (−∞ off the plate): points in it above the bound cannot touch.
    /// The square is widened by a cell, so rounding at its edge never leaves a cell out.
    pub fn max_height_near(&self, x: f64, y: f64, radius: f64) -> f64 {
        let (k, half) = (self.cells_per_m, self.half_extent_m);
        let r = radius + 1.0 / k[0].min(k[1]);
        let x_range = [(x - r + half[0]) * k[0], (x + r + half[0]) * k[0]];
        let z_range = [(-(y + r) + half[1]) * k[1], (-(y - r) + half[1]) * k[1]];
        let span = |g: [f64; 2], cells: usize| -> Option<(usize, usize)> {
            if !(g[1] >= 0.0 && g[0] <= cells as f64) {
                return None;
            }
            let cell = |v: f64| (v.clamp(0.0, cells as f64) as i64 as usize).min(cells - 1);
            Some((cell(g[0]) / TILE_CELLS, cell(g[1]) / TILE_CELLS))
        };
        let (Some((j0, j1)), Some((i0, i1))) =
            (span(x_range, self.cells[0]), span(z_range, self.cells[1]))
        else {
            return f64::NEG_INFINITY;
        };
        let s = &self.surface;
        let mut m = f64::NEG_INFINITY;
        for tj in j0..=j1 {
            for &v in &s.tile_max[i0 + tj * s.tiles[0]..=i1 + tj * s.tiles[0]] {
                m = m.max(v);
            }
        }
        m
    }

    /// Surface height and normal below world point (x, y); `None` off the plate.
    #[inline(always)]
    pub fn surface_at(&self, x: f64, y: f64) -> Option<SurfaceSample> {
        let (on_plate, s) = self.surface_at_clamped(x, y);
        on_plate.then_some(s)
    }

    /// Whether (x, y) is over the plate, and `surface_at` there, or off the plate that of the
    /// nearest cell's edge (some valid sample): no branch, for loops over many points.
    #[inline(always)]
    pub fn surface_at_clamped(&self, x: f64, y: f64) -> (bool, SurfaceSample) {
        let (on_plate, at) = self.locate(x, y);
        (on_plate, self.sample(at))
    }

    /// The two halves of `surface_at_clamped`, for loops that run each over many points (short
    /// loop bodies keep more points in flight): where (x, y) falls, then the sample there.
    #[inline(always)]
    pub fn locate_clamped(&self, x: f64, y: f64) -> (bool, Located) {
        self.locate(x, y)
    }

    /// The surface at a point this plate's `locate_clamped` found.
    #[inline(always)]
    pub fn sample(&self, at: Located) -> SurfaceSample {
        let d = self.field.heights().data();
        let (base, sx, sz) = plane(d, self.field.heights().nrows(), at.key);
        let inv = self.surface.inv_normal_len[at.key];
        // The normal (−∂h/∂x, 1, −∂h/∂z) in local axes, to the world's (x, −z_local, y_local).
        let (dydx, dydz) = (sx * self.cells_per_m[0], sz * self.cells_per_m[1]);
        SurfaceSample {
            height_m: base + at.u * sx + at.v * sz,
            normal: [-dydx * inv, dydz * inv, inv],
        }
    }

    /// `surface_at` without the table of normal lengths, each computed where it is asked for
    /// (the reference the table is tested against).
    pub fn surface_at_direct(&self, x: f64, y: f64) -> Option<SurfaceSample> {
        let (on_plate, at) = self.locate(x, y);
        if !on_plate {
            return None;
        }
        let (base, sx, sz) =
            plane(self.field.heights().data(), self.field.heights().nrows(), at.key);
        // Slopes multiply by cells per metre instead of dividing by the cell size.
        let (dydx, dydz) = (sx * self.cells_per_m[0], sz * self.cells_per_m[1]);
        // Local normal (−dy/dx, 1, −dy/dz); world = (lx, lz_up → world z, −lz → world y).
        let (nx, ny_local, nz_local) = (-dydx, 1.0, -dydz);
        let inv = 1.0 / (nx * nx + ny_local * ny_local + nz_local * nz_local).sqrt();
        Some(SurfaceSample {
            height_m: base + at.u * sx + at.v * sz,
            normal: [nx * inv, -nz_local * inv, ny_local * inv],
        })
    }

    /// Whether (x, y) is over the plate, and the triangle below it with the point's cell
    /// coordinates in it (off the plate: of the point clamped onto its edge).
    #[inline(always)]
    fn locate(&self, x: f64, y: f64) -> (bool, Located) {
        // Cell (i, j) as parry's `cell_at_point` finds it, with the divisions precomputed.
        let gx = (x + self.half_extent_m[0]) * self.cells_per_m[0];
        let gz = (-y + self.half_extent_m[1]) * self.cells_per_m[1];
        let on_plate = gx >= 0.0 && gz >= 0.0 && gx <= self.cells_f[0] && gz <= self.cells_f[1];
        // On the plate the clamps change nothing; off it they keep the indices valid.
        let (gx, gz) = (gx.clamp(0.0, self.cells_f[0]), gz.clamp(0.0, self.cells_f[1]));
        // gx, gz ≥ 0 here, so truncation is floor (and skips a libm call on baseline x86-64).
        // Conversions go through i64, one instruction each way (u64's need fix-ups); the cell
        // indices are small, so the numbers are the same (NaN converts to 0).
        let j = (gx as i64).min(self.cells[0] as i64 - 1);
        let i = (gz as i64).min(self.cells[1] as i64 - 1);
        let u = (gx - j as f64).clamp(0.0, 1.0);
        let v = (gz - i as f64).clamp(0.0, 1.0);
        let (i, j) = (i as usize, j as usize);
        // Parry's default split: triangles (p00, p10, p01) and (p10, p11, p01).
        let upper = u + v > 1.0;
        // Column-major heights: (i, j) at i + j · nrows.
        let key = 2 * (i + j * self.field.heights().nrows()) + usize::from(upper);
        (on_plate, Located { key, u, v })
    }
}

/// Where a point falls on the plate: its triangle (`2 · cell + upper`) and cell coordinates.
/// The default is the first triangle's corner (valid on every plate).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Located {
    key: usize,
    u: f64,
    v: f64,
}

/// Gaussian-filtered white noise scaled to the configured RMS.
fn roughness<R: Rng>(
    nrows: usize,
    ncols: usize,
    cfg: &PlateConfig,
    rng: &mut R,
) -> Result<Vec<f64>> {
    let n = nrows * ncols;
    let what = "the plate heightfield";
    if cfg.roughness_rms_m == 0.0 {
        return memory::filled(what, n, 0.0);
    }
    let mut a: Vec<f64> = memory::empty(what, n)?;
    a.extend((0..n).map(|_| -> f64 { StandardNormal.sample(rng) }));
    let sigma = (cfg.roughness_correlation_m / cfg.cell_m).max(0.3);
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> =
        (-radius..=radius).map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let mut b = memory::filled(what, n, 0.0)?;
    // Along rows (i, column-major: stride 1), then along columns (stride nrows); clamped edges.
    blur(&a, &mut b, nrows, ncols, &kernel, radius, true);
    blur(&b, &mut a, nrows, ncols, &kernel, radius, false);
    let mean = a.iter().sum::<f64>() / n as f64;
    let rms = (a.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64).sqrt();
    let s = if rms > 0.0 { cfg.roughness_rms_m / rms } else { 0.0 };
    a.iter_mut().for_each(|v| *v = (*v - mean) * s);
    Ok(a)
}

fn blur(
    src: &[f64],
    dst: &mut [f64],
    nrows: usize,
    ncols: usize,
    kernel: &[f64],
    radius: isize,
    along_i: bool,
) {
    for j in 0..ncols {
        for i in 0..nrows {
            let (mut acc, mut wsum) = (0.0, 0.0);
            for (k, w) in (-radius..=radius).zip(kernel) {
                let (ii, jj) = if along_i {
                    (i as isize + k, j as isize)
                } else {
                    (i as isize, j as isize + k)
                };
                if ii < 0 || jj < 0 || ii >= nrows as isize || jj >= ncols as isize {
                    continue;
                }
                acc += w * src[ii as usize + jj as usize * nrows];
                wsum += w;
            }
            dst[i + j * nrows] = acc / wsum;
        }
    }
}

/// Shallow round pits (a paraboloid profile) at Poisson-distributed places.
fn add_pores<R: Rng>(
    heights: &mut [f64],
    nrows: usize,
    ncols: usize,
    cfg: &PlateConfig,
    rng: &mut R,
) {
    if cfg.pore_radius_m <= 0.0 || cfg.pore_depth_m <= 0.0 || cfg.pore_density_per_m2 <= 0.0 {
        return;
    }
    let count = (cfg.pore_density_per_m2 * cfg.length_m * cfg.width_m).round() as usize;
    let r_cells = (cfg.pore_radius_m / cfg.cell_m).ceil() as isize;
    for _ in 0..count {
        let ci = rng.random_range(0.0..(nrows - 1) as f64);
        let cj = rng.random_range(0.0..(ncols - 1) as f64);
        let radius = cfg.pore_radius_m * rng.random_range(0.6..1.4);
        let depth = cfg.pore_depth_m * rng.random_range(0.5..1.5);
        for di in -r_cells..=r_cells + 1 {
            for dj in -r_cells..=r_cells + 1 {
                let (i, j) = (ci.floor() as isize + di, cj.floor() as isize + dj);
                if i < 0 || j < 0 || i >= nrows as isize || j >= ncols as isize {
                    continue;
                }
                let dist = ((i as f64 - ci).powi(2) + (j as f64 - cj).powi(2)).sqrt() * cfg.cell_m;
                if dist < radius {
                    let q = dist / radius;
                    heights[i as usize + j as usize * nrows] -= depth * (1.0 - q * q);
                }
            }
        }
    }
}
