//! The τ window: which part of the time axis SI-HKS looks at.
//!
//! Scaling a shape by β shifts its log-derivative signal by 2·log₂β along τ; the |DFT|
//! removes that shift only when the whole signal, with flat margins, lies inside the
//! window. So the window is a property of the library: chosen at ingest from every
//! shape's informative band ([`band`], or [`weyl_band`] before any eigensolve) widened by
//! the promised scale range ([`choose_window`]), stored in the index, used unchanged for
//! every query. A shape whose band does not fit is described as if scaled by the power
//! of two that centres its band in the window ([`placement`],
//! [`crate::ShapeSpectrum::scale_pow2`]): SI-HKS does not depend on scale, and a power of
//! two changes no bit but the exponents, so this is the shape at the library's scale, to
//! the window's flat margins. Only a band wider than the window cannot be placed.
//!
//! All bands and windows here are in τ = log₂ t (α = 2, the default of
//! [`crate::SiHksParams::alpha`]); [`band_alpha`] gives a band for another α.

use serde::{Deserialize, Serialize};

use crate::spectrum::ShapeSpectrum;

/// Lower edge of the informative band: t = `BAND_LO_FLAT / λ_max`. Below it every
/// retained mode has e^{−λt} > 0.99, so h is flat to the truncation and
/// |s| < 0.007, halving per unit of τ further down.
pub const BAND_LO_FLAT: f64 = 0.01;

/// Upper edge of the informative band: t = `BAND_HI_DECAY / λ₁`. Above it the first
/// non-constant mode has decayed by e^{−7} < 1e-3 and s vanishes faster than
/// exponentially in τ.
pub const BAND_HI_DECAY: f64 = 7.0;

/// Flat margin (in τ units) that [`choose_window`] adds on each side of the promised
/// range and [`window_fit`] requires. Measured on cat-reference (k = 100, step 1/8; the
/// margin sweep in `tests/descriptor_invariance.rs` prints the table): the mean relative
/// SI-HKS change of the cat scaled by 0.01 (the band's small-t end at the window's edge,
/// where s decays only by half per unit τ) is 7.9e-4 at margin 0, 1.9e-4 at 2, 9.4e-5 at
/// 3, 4.7e-5 at 4; by 100 (large-t end, super-exponential decay) 1.3e-4 at 0 and 1.6e-8
/// at 3. 3 keeps both ends under 1e-4 for 6 extra τ units (~50 samples).
pub const WINDOW_MARGIN: f64 = 3.0;

/// A uniform τ grid τ_i = min + i·step, i = 0..=round((max − min)/step) (both ends
/// included, as refpy's `tau_grid`); t = α^τ.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TauWindow {
    /// First τ sample.
    pub min: f64,
    /// Last τ sample.
    pub max: f64,
    /// Spacing. 1/8 by default: scale invariance is the same from 1/16 to 1/2 (the
    /// log-derivative is smooth on the scale of one τ unit; step sweep in
    /// `tests/descriptor_invariance.rs`: worst change over 0.01×..100× 8.1e-5 at 1/16,
    /// 7.9e-5 at 1/8, 6.9e-5 at 1/2). Values on one window differ from step 1/16's by
    /// 1e-3 at 1/8 and 7e-3 at 1/2, because the DFT period N·Δτ = span + Δτ moves the bin
    /// frequencies: never mix steps in one index.
    /// 1/8 keeps about 400 samples over a window twice as wide as the paper's.
    pub step: f64,
}

impl Default for TauWindow {
    /// −34.75..18.125 step 1/8 (424 samples): [`choose_window`] on the bands of the three
    /// shared reference meshes (cat [−18.42, −1.36], lion [−17.67, −0.64], horse
    /// [−15.43, 1.71]; about unit size) for 0.01×..100×, checked by
    /// `weyl_band_against_measured_bands`. An index replaces it with the window chosen
    /// for its own library.
    fn default() -> Self {
        Self {
            min: -34.75,
            max: 18.125,
            step: 0.125,
        }
    }
}

impl TauWindow {
    /// The window of an area-normalised index ([`crate::SiHksParams::area_normalised`])
    /// with the default 100 eigenpairs: −17..2, step 1/8 (153 samples), which is
    /// [`area_normalised_window`]`(100, 1/8)` (a test checks it).
    pub const AREA_NORMALISED: TauWindow = TauWindow {
        min: -17.0,
        max: 2.0,
        step: 0.125,
    };

    /// Number of samples.
    pub fn len(&self) -> usize {
        if !(self.step > 0.0 && self.max >= self.min && self.min.is_finite()) {
            return 0;
        }
        // Saturating: a window of 10⁶⁰⁰ samples must not wrap to 0 (f64 → usize saturates).
        (((self.max - self.min) / self.step).round() as usize).saturating_add(1)
    }

    /// True when the window has no samples (bad step or max < min).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The τ samples.
    pub fn taus(&self) -> Vec<f64> {
        (0..self.len())
            .map(|i| self.min + self.step * i as f64)
            .collect()
    }
}

/// The informative τ band (α = 2) of a spectrum: the union over its described components
/// of [log₂(`BAND_LO_FLAT`/λ_max), log₂(`BAND_HI_DECAY`/λ₁)]. Cheap: eigenvalues only.
/// (NaN, NaN) when no component has eigenpairs.
pub fn band(s: &ShapeSpectrum) -> (f64, f64) {
    band_alpha(s, 2.0)
}

/// [`band`] in τ = log_α t.
pub fn band_alpha(s: &ShapeSpectrum, alpha: f64) -> (f64, f64) {
    let lg = |x: f64| x.ln() / alpha.ln();
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in &s.components {
        if c.too_small || c.k() == 0 {
            continue;
        }
        let lam = c.clamped_values();
        let top = lam.iter().cloned().fold(0.0, f64::max);
        let Some(first) = c.first_nonzero() else {
            continue;
        };
        lo = lo.min(lg(BAND_LO_FLAT / top));
        hi = hi.max(lg(BAND_HI_DECAY / first));
    }
    if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (f64::NAN, f64::NAN)
    }
}

/// [`band`] in the τ units SI-HKS uses with `params`: shifted by −log_α of each part's
/// area when [`crate::SiHksParams::area_normalised`]. This is the band to compare with
/// `params.window`.
pub fn sihks_band(s: &ShapeSpectrum, params: &crate::SiHksParams) -> (f64, f64) {
    let lg = |x: f64| x.ln() / params.alpha.ln();
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in &s.components {
        if c.too_small || c.k() == 0 {
            continue;
        }
        let Some(first) = c.first_nonzero() else {
            continue;
        };
        let top = c.clamped_values().into_iter().fold(0.0, f64::max);
        let unit = params.time_unit(c);
        lo = lo.min(lg(BAND_LO_FLAT / (top * unit)));
        hi = hi.max(lg(BAND_HI_DECAY / (first * unit)));
    }
    if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (f64::NAN, f64::NAN)
    }
}

/// λ₁ · area / 4π measured on the shared meshes (cat, lion, horse: see the
/// `weyl_constants` test); the smallest of them with a safety factor of 2, because a
/// more elongated shape has a smaller λ₁.
pub const WEYL_LAMBDA1: f64 = 0.25;

/// A band estimate before any eigensolve, from the surface area alone (Weyl's law
/// λ_k ≈ 4πk / area): lower edge from λ_k, upper edge from λ₁ ≈ `WEYL_LAMBDA1`·4π/area.
/// Good to about ±1 in τ on the shared meshes at the lower edge; the upper edge is
/// deliberately generous (elongated shapes have small λ₁). Use [`band`] when eigenvalues
/// exist.
pub fn weyl_band(area: f64, k: usize) -> (f64, f64) {
    if !(area > 0.0 && k >= 2) {
        return (f64::NAN, f64::NAN);
    }
    let four_pi = 4.0 * std::f64::consts::PI;
    let lam_k = four_pi * (k - 1) as f64 / area;
    let lam_1 = WEYL_LAMBDA1 * four_pi / area;
    (
        (BAND_LO_FLAT / lam_k).log2(),
        (BAND_HI_DECAY / lam_1).log2(),
    )
}

/// The τ window of area-normalised SI-HKS for `k` eigenpairs per part: the Weyl band of
/// a unit-area part ([`weyl_band`]`(1, k)`, [−16.9, 1.2] for k = 100) snapped outwards to
/// whole τ, with no margin. In units of each part's area a scaled shape's signal does
/// not move along τ, so the margins that absolute time needs for the |DFT|'s shift
/// invariance only pad the signal with flat samples, and bins 1..6 of a DFT over a window
/// twice the band's width spend their resolution on the padding. Measured on the
/// development data (docs/passes.md, "Fifth pass"): −22..6 with margins 0.912 mAP, windows within
/// the band 0.926–0.937.
pub fn area_normalised_window(k: usize, step: f64) -> TauWindow {
    let (lo, hi) = weyl_band(1.0, k.max(2));
    TauWindow {
        min: lo.floor(),
        max: hi.ceil(),
        step,
    }
}

/// The window that holds every band, scaled by any factor in `scale_range`, with
/// [`WINDOW_MARGIN`] on both sides; the ends snapped outwards to multiples of `step`.
/// Non-finite bands are ignored; with none left, the default window (with `step`).
pub fn choose_window(bands: &[(f64, f64)], scale_range: (f64, f64), step: f64) -> TauWindow {
    let (s_lo, s_hi) = ordered(scale_range);
    let Some((lo, hi)) = band_union(bands) else {
        return TauWindow {
            step,
            ..TauWindow::default()
        };
    };
    let lo = lo + 2.0 * s_lo.log2() - WINDOW_MARGIN;
    let hi = hi + 2.0 * s_hi.log2() + WINDOW_MARGIN;
    TauWindow {
        min: (lo / step).floor() * step,
        max: (hi / step).ceil() * step,
        step,
    }
}

/// The smallest interval holding every band whose ends are both finite; `None` when no
/// band is.
pub fn band_union(bands: &[(f64, f64)]) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for &(a, b) in bands {
        if a.is_finite() && b.is_finite() {
            lo = lo.min(a.min(b));
            hi = hi.max(a.max(b));
        }
    }
    lo.is_finite().then_some((lo, hi))
}

fn ordered((a, b): (f64, f64)) -> (f64, f64) {
    let (a, b) = (
        a.abs().max(f64::MIN_POSITIVE),
        b.abs().max(f64::MIN_POSITIVE),
    );
    (a.min(b), a.max(b))
}

/// Whether a band fits a window; what to do if not.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowFit {
    /// The band, scaled by every factor in the range, lies inside the window with
    /// [`WINDOW_MARGIN`] on both sides.
    pub fits: bool,
    /// When it does not fit but would at some scale: the factor to scale the shape by so
    /// its band (over the scale range) sits in the middle of the window. `None` when it fits, or when the band
    /// is wider than the window allows.
    pub suggested_scale: Option<f64>,
    /// Room below the (scaled) band, in τ units (negative: sticks out).
    pub room_below: f64,
    /// Room above the (scaled) band, in τ units.
    pub room_above: f64,
}

/// Does `band` (from [`band`]), scaled by any factor in `scale_range` (`(1.0, 1.0)` for a
/// query as given), fit `window` with [`WINDOW_MARGIN`]? Queries use it to warn.
pub fn window_fit(band: (f64, f64), window: &TauWindow, scale_range: (f64, f64)) -> WindowFit {
    if !(band.0.is_finite() && band.1.is_finite()) {
        return WindowFit {
            fits: false,
            suggested_scale: None,
            room_below: f64::NAN,
            room_above: f64::NAN,
        };
    }
    let (s_lo, s_hi) = ordered(scale_range);
    let lo = band.0.min(band.1) + 2.0 * s_lo.log2();
    let hi = band.0.max(band.1) + 2.0 * s_hi.log2();
    let room_below = lo - window.min;
    let room_above = window.max - hi;
    // Snapping and rounding move the ends by far less than this.
    let eps = 1e-9;
    let fits = room_below >= WINDOW_MARGIN - eps && room_above >= WINDOW_MARGIN - eps;
    let suggested_scale = if fits {
        None
    } else {
        let usable = window.max - window.min - 2.0 * WINDOW_MARGIN;
        (hi - lo <= usable).then(|| {
            let shift = (window.min + window.max) / 2.0 - (lo + hi) / 2.0;
            2f64.powf(shift / 2.0)
        })
    };
    WindowFit {
        fits,
        suggested_scale,
        room_below,
        room_above,
    }
}

/// The largest |k| [`placement`] uses: 2^±500 ≈ 10^±150, beyond any mesh whose areas are
/// finite in f64 (area ∝ scale², and squared areas appear in the cotangent weights).
pub const MAX_RESCALE_EXPONENT: i32 = 500;

/// Where a shape's band goes in a window: describe the shape as if scaled by 2^`exponent`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Placement {
    /// k: the shape is described as if scaled by 2^k, which moves its band by 2k in τ.
    /// 0 whenever the band fits as given, so a library shape re-queried at its own scale
    /// gets its stored bag bit for bit.
    pub exponent: i32,
    /// The moved band fits the window with [`WINDOW_MARGIN`]. False only for a band too
    /// wide for the window (or without finite ends); `exponent` then centres it.
    pub fits: bool,
}

/// The band of the shape scaled by 2^`k`: both ends moved by 2k.
pub fn shift_band(band: (f64, f64), k: i32) -> (f64, f64) {
    let d = 2.0 * k as f64;
    (band.0 + d, band.1 + d)
}

/// The power of two that brings `band` into `window` (see [`Placement`]): 0 when it fits
/// as given, else the one that centres it. The exponents whose moved band fits form an
/// interval around the centring value, so if any fits, the nearest integer does. None
/// fits when the band is wider than the window less its margins, or narrower by less
/// than the 2 τ step of a power of two and unluckily placed.
pub fn placement(band: (f64, f64), window: &TauWindow) -> Placement {
    let (lo, hi) = (band.0.min(band.1), band.0.max(band.1));
    if !(lo.is_finite() && hi.is_finite()) || window.is_empty() {
        return Placement {
            exponent: 0,
            fits: false,
        };
    }
    let fits = |k: i32| window_fit(shift_band(band, k), window, (1.0, 1.0)).fits;
    if fits(0) {
        return Placement {
            exponent: 0,
            fits: true,
        };
    }
    let max = MAX_RESCALE_EXPONENT as f64;
    let centre = ((window.min + window.max) / 2.0 - (lo + hi) / 2.0) / 2.0;
    let exponent = centre.round().clamp(-max, max) as i32;
    Placement {
        exponent,
        fits: fits(exponent),
    }
}

/// 2^`k` for people: `2¹¹`, `2⁻¹⁰⁰`.
pub fn pow2_superscript(k: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("2");
    if k < 0 {
        s.push('⁻');
    }
    for c in k.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// A scale factor that reads at any magnitude: `2048`, `0.5`, `0.001`, `1.0e-30`, `3.2e6`
/// (four significant digits between 10⁻³ and 10⁴, else one decimal of scientific notation).
pub fn readable_factor(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e4).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{x:.1e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_normalised_constant_is_the_snapped_weyl_band_of_a_unit_part() {
        assert_eq!(
            area_normalised_window(100, 0.125),
            TauWindow::AREA_NORMALISED
        );
        // More eigenpairs resolve smaller times: the window grows at its lower end only.
        let w = area_normalised_window(400, 0.125);
        assert!(w.min < TauWindow::AREA_NORMALISED.min);
        assert_eq!(w.max, TauWindow::AREA_NORMALISED.max);
    }

    #[test]
    fn grid_matches_refpy() {
        let w = TauWindow {
            min: -19.0,
            max: 5.0,
            step: 1.0 / 16.0,
        };
        assert_eq!(w.len(), 385);
        let t = w.taus();
        assert_eq!(t[0], -19.0);
        assert!((t[384] - 5.0).abs() < 1e-12);
        assert!(TauWindow {
            min: 1.0,
            max: 0.0,
            step: 0.1
        }
        .is_empty());
    }

    #[test]
    fn chosen_window_fits_its_bands_across_the_range_and_no_further() {
        let bands = [(-18.4, -1.4), (-17.0, -2.0)];
        let w = choose_window(&bands, (0.01, 100.0), 0.125);
        for b in bands {
            assert!(window_fit(b, &w, (0.01, 100.0)).fits, "{w:?}");
            assert!(window_fit(b, &w, (1.0, 1.0)).fits);
        }
        // 1000x is outside the promise: the cat's band no longer fits, and the suggested
        // scale brings it back to the middle.
        let f = window_fit((-18.4, -1.4), &w, (1000.0, 1000.0));
        assert!(!f.fits);
        let s = f.suggested_scale.unwrap();
        let shift = 2.0 * (1000.0 * s).log2();
        let moved = (-18.4 + shift, -1.4 + shift);
        assert!(window_fit(moved, &w, (1.0, 1.0)).fits, "{f:?} {s}");
        // A band wider than the window can never fit.
        let narrow = TauWindow {
            min: -5.0,
            max: 5.0,
            step: 0.125,
        };
        assert_eq!(
            window_fit((-18.4, -1.4), &narrow, (1.0, 1.0)).suggested_scale,
            None
        );
        // Ends are multiples of the step.
        assert_eq!((w.min / 0.125).fract(), 0.0);
        assert_eq!((w.max / 0.125).fract(), 0.0);
    }

    #[test]
    fn weyl_band_moves_with_area_like_scaling() {
        let (a, b) = weyl_band(1.0, 100);
        let (c, d) = weyl_band(4.0, 100); // scale by 2: area x4, band +2
        assert!((c - a - 2.0).abs() < 1e-12 && (d - b - 2.0).abs() < 1e-12);
        assert!(weyl_band(0.0, 100).0.is_nan());
    }

    #[test]
    fn placement_keeps_fitting_bands_and_centres_the_rest() {
        let w = TauWindow {
            min: -36.0,
            max: 20.0,
            step: 0.125,
        };
        // Fits as given: never moved.
        assert_eq!(
            placement((-18.4, -1.4), &w),
            Placement {
                exponent: 0,
                fits: true
            }
        );
        // The cat ×0.001: band [-38.4, -21.2] runs off the bottom; centre is -8.
        let p = placement((-38.4, -21.2), &w);
        assert!(p.fits);
        assert_eq!(p.exponent, 11); // shift +22: [-16.4, 0.8], centre -7.8
                                    // ×1e30 (band +199.3) and ×1e-30: brought back within one τ of the centre.
        for d in [199.3, -199.3, 1000.0] {
            let b = (-18.4 + d, -1.4 + d);
            let p = placement(b, &w);
            assert!(p.fits, "{d}: {p:?}");
            let m = shift_band(b, p.exponent);
            assert!(((m.0 + m.1) / 2.0 + 8.0).abs() <= 1.0, "{d}: {m:?}");
        }
        let narrow = TauWindow {
            min: -20.0,
            max: 0.0,
            step: 0.125,
        };
        let b = (-13.0 + 40.0, -5.5 + 40.0); // 7.5 wide, usable 14
        let p = placement(b, &narrow);
        assert!(p.fits, "{p:?}");
        // Too wide: centred, and says it does not fit.
        let p = placement((-30.0, 0.0), &narrow);
        assert!(!p.fits);
        let m = shift_band((-30.0, 0.0), p.exponent);
        assert!(((m.0 + m.1) / 2.0 + 10.0).abs() <= 1.0, "{m:?}");
        // Narrower than the window but no even shift fits: usable [-17, -3], band 13.5
        // wide, needs a shift in [-1.5, -1].
        let p = placement((-15.5, -2.0), &narrow);
        assert!(!p.fits);
        // 13.5 wide, needing a shift in [-2, -1.5]: k = -1 (shift -2) fits, at the margin.
        assert!(placement((-15.0, -1.5), &narrow).fits);
        assert!(!placement((f64::NAN, 1.0), &w).fits);
    }

    #[test]
    fn factors_read_at_any_magnitude() {
        assert_eq!(pow2_superscript(11), "2¹¹");
        assert_eq!(pow2_superscript(-100), "2⁻¹⁰⁰");
        assert_eq!(pow2_superscript(0), "2⁰");
        assert_eq!(readable_factor(2048.0), "2048");
        assert_eq!(readable_factor(0.5), "0.5");
        assert_eq!(readable_factor(0.001), "0.001");
        assert_eq!(readable_factor(0.0123456), "0.01235");
        assert_eq!(readable_factor(1.0 / 3.0), "0.3333");
        assert_eq!(readable_factor(1e-30), "1.0e-30");
        assert_eq!(readable_factor(2f64.powi(-100)), "7.9e-31");
        assert_eq!(readable_factor(3.2e6), "3.2e6");
    }
}
