//! Exponentially Weighted Residual Correction (EWRC, Sec. III-E): corrects FFPM forces with
//! the residuals of past frames whose F/T readings have arrived, and predicts forward to the
//! control ticks between camera frames.
//!
//! # Time and delay
//!
//! `t` counts camera frames (50 Hz). F_p(t) is the FFPM force of frame t, F_r(t) the F/T force
//! measured at frame t, e(t) = F_r(t) − F_p(t). F_r(t) arrives `d` = [`EwrcConfig::delay_frames`]
//! frames late: [`Ewrc::update_frame`] at frame t takes F_p(t) and the reading that has just
//! arrived, F_r(t − d). So e(t − k) is usable only for **k ≥ d**; the struct cannot hold a newer
//! reading, which makes that invariant structural.
//!
//! # Reading of Eq. 14 (correction)
//!
//! F_c(t) = F_p(t) + S(t),  S(t) = Σ_{k=d}^{d+K} α^k · e(t − k)
//!
//! This is Eq. 14 with its lower limit read as the delay: the paper writes k = T … K + T with T
//! both the stack length and the lag ("F_p(t) is acquired with a lag of T"), and the two are
//! equal there (T = 4). The range keeps the printed K + 1 terms (k = 4, 5, 6 for d = 4, K = 2).
//! Remark 1's "e(t − k), k ≥ K" would use e(t − 2), whose reading has not arrived when d = 4,
//! so it is read as a typo for k ≥ T. Residuals that do not exist yet (start-up) or whose
//! reading never came (`None`, or a non-finite value) contribute 0. `e` is the raw FFPM residual,
//! not a corrected one, so S is a fixed linear filter of past residuals: a constant FFPM bias b
//! leaves b · (1 − Σ α^k). Σ_{k=4}^{6} 0.8^k = 0.9994, so α = 0.8 removes a constant bias almost
//! fully; α = 0.5 would remove only 11 % of it.
//!
//! # Reading of Eq. 16–21 (P-step prediction)
//!
//! Control runs at 200 Hz, the camera at 50 Hz: [`Ewrc::predict`]`(p)` is the force at the p-th
//! control tick after frame t, p = 0 … [`EwrcConfig::prediction_steps`] (3). `(1 − α)` in
//! Eq. 17–21 comes from setting β = 1 − α (Remark 2); both forms write β where the paper
//! writes 1 − α and keep it as its own parameter. To reproduce the paper exactly, set
//! `printed_form: true, beta: 1 − alpha`.
//!
//! * **Printed** (`printed_form: true`): Eq. 21, F̂(t + P) = F_c(t) − Σ_{i=0}^{P} β^i · S(t)
//!   (Eq. 20 at P = 1: F_c − (2 − α) S).
//! * **Consistent** (default): F̂(t + P) = F_c(t) + (1 − β^P) · S(t).
//!   Why: the first line of Eq. 19, (1 − α) F_p(t) + α F_r(t) + S(t), becomes after the
//!   paper's own substitution F_r → F_c and F_p = F_c − S (Eq. 14)
//!   F_c − (1 − α) S + S = F_c + α S. The printed second line writes "− S" for the last "+ S",
//!   and Eq. 20 – 21 inherit that sign, giving F_c − (2 − α) S. Keeping Eq. 21's geometric
//!   weights and fixing that sign, each further tick adds α β^{i−1} S, i = 1 … P, which sums to
//!   (1 − β^P) S.
//!
//! In **both** forms P = 0 returns F_c(t), as Remark 3 requires; printed Eq. 21 taken
//! literally at P = 0 would give F_c − S = F_p(t), the uncorrected force.
//!
//! # Defaults
//!
//! α = 0.6 and β = 0.6 (K kept at the paper's 2), tuned on the validation split of the
//! simulated dataset with the shipped model by `tactile-gym ewrc-eval`; docs/results/ewrc.md has
//! the scores. At α = 0.6 the weights Σ_{k=4}^{6} α^k = 0.25 remove only a quarter of a constant
//! bias: the FFPM error four frames ago predicts only a small part of today's, so trusting it
//! fully (α = 0.8) over-corrects. β is not Remark 2's 1 − α, because both prediction forms add
//! multiples of S between frames, and S holds the bias and noise of past residuals as well as
//! the lag error, so adding it again over-corrects. [`correct_frames`] and [`observe_rows`] run
//! EWRC over recorded series, for tuning and scoring other settings.

use serde::{Deserialize, Serialize};

use crate::error::{FfpmError, Result};

/// EWRC parameters; [`Default`] follows the paper where it gives values (T = 4, K = 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EwrcConfig {
    /// α ∈ (0, 1), the residual weight base of Eq. 14. Default 0.6 (see the module docs).
    pub alpha: f64,
    /// β ∈ [0, 1), the prediction weight of Eq. 16 (1 − α in Eq. 17–21). Default 0.6; β → 1
    /// makes [`Ewrc::predict`] hold F_c(t) in the consistent form (see the module docs).
    pub beta: f64,
    /// d ≥ 1, the camera frames by which an F/T reading arrives late (the paper's T). Default 4.
    pub delay_frames: usize,
    /// K, the residuals used are k = d … d + K (K + 1 of them). Default 2.
    pub horizon: usize,
    /// The largest P of [`Ewrc::predict`]: control ticks between two camera frames. Default 3
    /// (200 Hz control, 50 Hz camera).
    pub prediction_steps: usize,
    /// Use Eq. 20 – 21 with their printed signs instead of the consistent form.
    pub printed_form: bool,
}

impl Default for EwrcConfig {
    fn default() -> Self {
        Self {
            alpha: 0.6,
            beta: 0.6,
            delay_frames: 4,
            horizon: 2,
            prediction_steps: 3,
            printed_form: false,
        }
    }
}

/// Longest history (d + K + 1 frames) a config may ask for.
const MAX_HISTORY: usize = 10_000;

impl EwrcConfig {
    /// Checks every field; the error names the first bad one and its allowed range.
    pub fn validate(&self) -> Result<()> {
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(FfpmError::config(
                "alpha",
                format!("must be in (0, 1), got {}", self.alpha),
            ));
        }
        if !(self.beta >= 0.0 && self.beta < 1.0) {
            return Err(FfpmError::config("beta", format!("must be in [0, 1), got {}", self.beta)));
        }
        if self.delay_frames == 0 {
            return Err(FfpmError::config(
                "delay_frames",
                "must be at least 1: a reading never arrives in its own frame",
            ));
        }
        if self.delay_frames.saturating_add(self.horizon) >= MAX_HISTORY {
            return Err(FfpmError::config(
                "horizon",
                format!("delay_frames + horizon must be below {MAX_HISTORY}"),
            ));
        }
        if self.prediction_steps > MAX_HISTORY {
            return Err(FfpmError::config(
                "prediction_steps",
                format!("must be at most {MAX_HISTORY}"),
            ));
        }
        Ok(())
    }
}

/// EWRC state for one env: the last d + 1 FFPM forces and the last K + 1 residuals.
#[derive(Debug, Clone)]
pub struct Ewrc {
    cfg: EwrcConfig,
    /// α^(d + j) for the residual e(t − d − j), j = 0 … K.
    weights: Vec<f64>,
    /// F_p(t − d) … F_p(t), a ring written at `fp_next`.
    fp_hist: Vec<[f64; 3]>,
    fp_next: usize,
    /// e(t − d − j) at slot (res_next − 1 − j) mod (K + 1).
    residuals: Vec<Option<[f64; 3]>>,
    res_next: usize,
    frames: usize,
    fp_now: [f64; 3],
    correction: [f64; 3],
}

impl Ewrc {
    pub fn new(cfg: EwrcConfig) -> Result<Self> {
        cfg.validate()?;
        let d = cfg.delay_frames;
        let weights = (0..=cfg.horizon).map(|j| cfg.alpha.powi(pow_exp(d + j))).collect();
        Ok(Self {
            cfg,
            weights,
            fp_hist: vec![[0.0; 3]; d + 1],
            fp_next: 0,
            residuals: vec![None; cfg.horizon + 1],
            res_next: 0,
            frames: 0,
            fp_now: [0.0; 3],
            correction: [0.0; 3],
        })
    }

    pub fn config(&self) -> &EwrcConfig {
        &self.cfg
    }

    /// Forgets all history (episode reset).
    pub fn reset(&mut self) {
        self.residuals.fill(None);
        self.fp_next = 0;
        self.res_next = 0;
        self.frames = 0;
        self.fp_now = [0.0; 3];
        self.correction = [0.0; 3];
    }

    /// Camera frames seen since the last reset.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Advances one camera frame t: `fp` is F_p(t); `fr_delayed` is the F/T reading that
    /// arrived at this frame, F_r(t − d), or `None` if none did. A non-finite reading counts as
    /// `None`. A non-finite `fp` is refused and leaves the state unchanged.
    pub fn update_frame(&mut self, fp: [f64; 3], fr_delayed: Option<[f64; 3]>) -> Result<()> {
        if !fp.iter().all(|v| v.is_finite()) {
            return Err(FfpmError::shape("finite FFPM forces", format!("{fp:?}")));
        }
        let d = self.cfg.delay_frames;
        self.fp_hist[self.fp_next] = fp;
        self.fp_next = (self.fp_next + 1) % (d + 1);
        self.frames += 1;
        // The ring now holds F_p(t − d) … F_p(t); the oldest is at `fp_next`.
        let fp_delayed = (self.frames > d).then(|| self.fp_hist[self.fp_next]);
        let residual = match (fr_delayed.filter(|r| r.iter().all(|v| v.is_finite())), fp_delayed) {
            (Some(fr), Some(fp_d)) => Some([fr[0] - fp_d[0], fr[1] - fp_d[1], fr[2] - fp_d[2]]),
            _ => None,
        };
        self.residuals[self.res_next] = residual;
        self.res_next = (self.res_next + 1) % self.residuals.len();
        self.fp_now = fp;
        self.correction = self.weighted_residuals();
        Ok(())
    }

    /// S(t) = Σ_{k=d}^{d+K} α^k e(t − k), the correction term of Eq. 14.
    pub fn correction(&self) -> [f64; 3] {
        self.correction
    }

    /// F_c(t) = F_p(t) + S(t) (Eq. 14). Zero before the first frame.
    pub fn correct(&self) -> [f64; 3] {
        add(self.fp_now, self.correction, 1.0)
    }

    /// The force `p` control ticks after the current frame (Eq. 20 – 21 in the configured form;
    /// see the module docs). `p = 0` is [`correct`](Self::correct); `p` above
    /// [`EwrcConfig::prediction_steps`] is clamped to it.
    pub fn predict(&self, p: usize) -> [f64; 3] {
        let p = p.min(self.cfg.prediction_steps);
        if p == 0 {
            return self.correct();
        }
        let beta = self.cfg.beta;
        let gain = if self.cfg.printed_form {
            // −Σ_{i=0}^{P} β^i
            -(0..=p).map(|i| beta.powi(pow_exp(i))).sum::<f64>()
        } else {
            1.0 - beta.powi(pow_exp(p))
        };
        add(self.correct(), self.correction, gain)
    }

    fn weighted_residuals(&self) -> [f64; 3] {
        let n = self.residuals.len();
        let mut s = [0.0; 3];
        for (j, w) in self.weights.iter().enumerate() {
            // j = 0 is the newest residual, e(t − d).
            if let Some(e) = self.residuals[(self.res_next + n - 1 - j) % n] {
                s = add(s, e, *w);
            }
        }
        s
    }
}

fn add(a: [f64; 3], b: [f64; 3], scale: f64) -> [f64; 3] {
    [a[0] + scale * b[0], a[1] + scale * b[1], a[2] + scale * b[2]]
}

/// Exponents here are bounded by `MAX_HISTORY`, far inside `i32`.
fn pow_exp(n: usize) -> i32 {
    i32::try_from(n).unwrap_or(i32::MAX)
}

/// One env's EWRC at control rate, as [`ForceObserver`](crate::ForceObserver) runs it per env:
/// corrected at each camera frame (Eq. 14), predicted forward on the control ticks between
/// frames (Eq. 16 – 21).
#[derive(Debug, Clone)]
pub struct ControlRateEwrc {
    ewrc: Ewrc,
    /// Control ticks since the last frame.
    ticks_since_frame: usize,
}

impl ControlRateEwrc {
    pub fn new(cfg: EwrcConfig) -> Result<Self> {
        Ok(Self { ewrc: Ewrc::new(cfg)?, ticks_since_frame: 0 })
    }

    pub fn reset(&mut self) {
        self.ewrc.reset();
        self.ticks_since_frame = 0;
    }

    /// One control tick passes (every tick, with or without a frame).
    pub fn tick(&mut self) {
        self.ticks_since_frame += 1;
    }

    /// This tick brought a camera frame: `fp` its FFPM force, `fr_arrived` the F/T reading that
    /// arrived with it ([`Ewrc::update_frame`]).
    pub fn frame(&mut self, fp: [f64; 3], fr_arrived: Option<[f64; 3]>) -> Result<()> {
        self.ewrc.update_frame(fp, fr_arrived)?;
        self.ticks_since_frame = 0;
        Ok(())
    }

    /// The estimate now: F_c at a frame, the prediction `ticks_since_frame` ticks after it.
    pub fn estimate(&self) -> [f64; 3] {
        self.ewrc.predict(self.ticks_since_frame)
    }
}

fn check_rows(what: &str, len: usize, expected: usize) -> Result<()> {
    if len == expected {
        Ok(())
    } else {
        Err(FfpmError::shape(format!("{what} of {expected} rows"), format!("{len} rows")))
    }
}

/// EWRC over one recorded episode at frame rate: `fp[t]` is F_p(t), `fr_arrived[t]` the F/T
/// reading that arrives at frame t, F_r(t − d) (readings before frame d are never used; a
/// non-finite one counts as missing). Returns F_c(t) and S(t) of every frame.
pub fn correct_frames(
    fp: &[[f64; 3]],
    fr_arrived: &[[f64; 3]],
    cfg: &EwrcConfig,
) -> Result<Vec<([f64; 3], [f64; 3])>> {
    check_rows("fr_arrived", fr_arrived.len(), fp.len())?;
    let mut ewrc = Ewrc::new(*cfg)?;
    fp.iter()
        .zip(fr_arrived)
        .map(|(&fp, &fr)| {
            ewrc.update_frame(fp, Some(fr))?;
            Ok((ewrc.correct(), ewrc.correction()))
        })
        .collect()
}

/// EWRC at control rate over one recorded episode, as the env's observer runs it: `ticked[i]`
/// the camera ticked at control row i (row 0, the reset, must), `fp_held[i]` the FFPM force of
/// the newest frame after row i, `fr_arrived[i]` the F/T reading handed over at row i (both
/// read only where a frame ticked). Returns the estimate after every row.
pub fn observe_rows(
    ticked: &[bool],
    fp_held: &[[f64; 3]],
    fr_arrived: &[[f64; 3]],
    cfg: &EwrcConfig,
) -> Result<Vec<[f64; 3]>> {
    check_rows("fp_held", fp_held.len(), ticked.len())?;
    check_rows("fr_arrived", fr_arrived.len(), ticked.len())?;
    if ticked.first() == Some(&false) {
        return Err(FfpmError::shape("a camera frame at row 0 (the reset)", "no frame"));
    }
    let mut ewrc = ControlRateEwrc::new(*cfg)?;
    let mut out = Vec::with_capacity(ticked.len());
    for ((&tick, &fp), &fr) in ticked.iter().zip(fp_held).zip(fr_arrived) {
        ewrc.tick();
        if tick {
            ewrc.frame(fp, Some(fr))?;
        }
        out.push(ewrc.estimate());
    }
    Ok(out)
}
