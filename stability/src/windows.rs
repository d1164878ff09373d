//! Stability windows of a gain: where on a log axis the spectral radius is below 1 (docs/MODEL.md §6).

use serde::Serialize;

use crate::Error;

/// How a gain axis is scanned: a log grid, then bisection of every stable/unstable change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScanSettings {
    /// Smallest value of the grid.
    pub min: f64,
    /// Largest value of the grid.
    pub max: f64,
    /// Grid points per decade.
    pub points_per_decade: usize,
    /// Bisection stops when unstable/stable (or stable/unstable) < 1 + `relative_tolerance`.
    pub relative_tolerance: f64,
}

impl Default for ScanSettings {
    /// 1e-3 to 1e5 (the brief's α range), 20 points a decade, boundaries to 1e-6 relative
    /// (well past the 3 significant figures reported).
    fn default() -> Self {
        Self {
            min: 1e-3,
            max: 1e5,
            points_per_decade: 20,
            relative_tolerance: 1e-6,
        }
    }
}

impl ScanSettings {
    /// The log grid, `min` and `max` included.
    pub fn grid(&self) -> Vec<f64> {
        let decades = (self.max / self.min).log10();
        let count = (decades * self.points_per_decade as f64).ceil().max(1.0) as usize;
        (0..=count)
            .map(|i| self.min * (self.max / self.min).powf(i as f64 / count as f64))
            .collect()
    }
}

/// A stability boundary found by bisection: the loop is stable at `stable` and unstable at
/// `unstable`, which differ by less than the scan's relative tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Boundary {
    /// The boundary, geometric mean of the bracket.
    pub value: f64,
    /// `value` rounded to 3 significant figures (what the table prints).
    pub value_3sf: f64,
    /// The bracket's stable end.
    pub stable: f64,
    /// The bracket's unstable end.
    pub unstable: f64,
}

impl Boundary {
    fn new(stable: f64, unstable: f64) -> Self {
        let value = (stable * unstable).sqrt();
        Self {
            value,
            value_3sf: round_sig(value, 3),
            stable,
            unstable,
        }
    }
}

/// One interval of the gain axis on which the loop is stable. A missing bound (`None`, JSON
/// `null`) means the loop is still stable at that end of the scan: no boundary was found there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StableInterval {
    /// Lower boundary, if inside the scan.
    pub lower: Option<Boundary>,
    /// Upper boundary, if inside the scan.
    pub upper: Option<Boundary>,
}

impl StableInterval {
    /// Lower end: the boundary, or the scan's minimum when there is none.
    pub fn lower_or(&self, scan: &ScanSettings) -> f64 {
        self.lower.map_or(scan.min, |b| b.value)
    }

    /// Upper end: the boundary, or the scan's maximum when there is none.
    pub fn upper_or(&self, scan: &ScanSettings) -> f64 {
        self.upper.map_or(scan.max, |b| b.value)
    }

    /// Whether `x` lies inside (within the scan when a bound is missing).
    pub fn contains(&self, x: f64, scan: &ScanSettings) -> bool {
        self.lower_or(scan) <= x && x <= self.upper_or(scan)
    }

    /// The log-centre √(lower · upper): equal multiplicative margin to both ends.
    pub fn geometric_centre(&self, scan: &ScanSettings) -> f64 {
        (self.lower_or(scan) * self.upper_or(scan)).sqrt()
    }
}

/// The intervals of [min, max] on which `spectral_radius(x) < 1`, in increasing order.
///
/// The grid finds every change of stability between neighbouring grid points; a stable
/// interval narrower than a grid spacing is found from the grid's local minima of ρ: where an
/// unstable grid point is lower than its neighbours, ρ is minimised over the two cells around
/// it (golden section in log x, stopping at the first stable point). Bisection in log x then
/// refines every change to the scan's relative tolerance. (A window that leaves no trace in
/// the grid's values, a dip between two points that are not a local minimum, can still be
/// missed.)
pub fn stable_intervals(
    mut spectral_radius: impl FnMut(f64) -> Result<f64, Error>,
    scan: &ScanSettings,
) -> Result<Vec<StableInterval>, Error> {
    let grid = scan.grid();
    let mut rho = Vec::with_capacity(grid.len());
    for &x in &grid {
        rho.push(spectral_radius(x)?);
    }
    // Points (x, stable) in increasing x: the grid plus a stable point inside each dip.
    let mut points: Vec<(f64, bool)> = Vec::with_capacity(grid.len() + 4);
    points.push((grid[0], rho[0] < 1.0));
    for i in 1..grid.len() {
        let dip =
            i + 1 < grid.len() && rho[i] >= 1.0 && rho[i] < rho[i - 1] && rho[i] <= rho[i + 1];
        let found = if dip {
            stable_point_in(&mut spectral_radius, grid[i - 1], grid[i + 1], scan)?
        } else {
            None
        };
        if let Some((x, _)) = found {
            if x < grid[i] {
                points.push((x, true));
                points.push((grid[i], false));
            } else {
                points.push((grid[i], false));
                points.push((x, true));
            }
            continue;
        }
        points.push((grid[i], rho[i] < 1.0));
    }
    let mut intervals = Vec::new();
    let mut lower: Option<Option<Boundary>> = points[0].1.then_some(None);
    for w in points.windows(2) {
        let ((x0, stable0), (x1, stable1)) = (w[0], w[1]);
        if stable0 == stable1 {
            continue;
        }
        let (s, u) = if stable1 { (x1, x0) } else { (x0, x1) };
        let b = bisect(&mut spectral_radius, s, u, scan.relative_tolerance)?;
        if stable1 {
            lower = Some(Some(b));
        } else {
            intervals.push(StableInterval {
                lower: lower.take().flatten(),
                upper: Some(b),
            });
        }
    }
    if let Some(l) = lower {
        intervals.push(StableInterval {
            lower: l,
            upper: None,
        });
    }
    Ok(intervals)
}

/// Bisection in log x of a stability change: stable at `s`, unstable at `u`, to `tolerance`
/// relative.
pub fn bisect(
    mut spectral_radius: impl FnMut(f64) -> Result<f64, Error>,
    mut s: f64,
    mut u: f64,
    tolerance: f64,
) -> Result<Boundary, Error> {
    // At most ~60 halvings of a log bracket at f64 resolution: bounded however small the
    // tolerance.
    for _ in 0..200 {
        if (s / u).max(u / s) <= 1.0 + tolerance {
            break;
        }
        let mid = (s * u).sqrt();
        if mid == s || mid == u {
            break;
        }
        if spectral_radius(mid)? < 1.0 {
            s = mid;
        } else {
            u = mid;
        }
    }
    Ok(Boundary::new(s, u))
}

/// Golden-section minimisation of ρ over [a, b] in log x; returns the first point found with
/// ρ < 1 and its ρ, or None once the bracket is below the scan's tolerance.
fn stable_point_in(
    spectral_radius: &mut impl FnMut(f64) -> Result<f64, Error>,
    a: f64,
    b: f64,
    scan: &ScanSettings,
) -> Result<Option<(f64, f64)>, Error> {
    const INVERSE_GOLDEN: f64 = 0.618_033_988_749_894_9;
    let (mut lo, mut hi) = (a.ln(), b.ln());
    let mut x1 = hi - INVERSE_GOLDEN * (hi - lo);
    let mut x2 = lo + INVERSE_GOLDEN * (hi - lo);
    let mut f1 = spectral_radius(x1.exp())?;
    let mut f2 = spectral_radius(x2.exp())?;
    for _ in 0..200 {
        if f1 < 1.0 {
            return Ok(Some((x1.exp(), f1)));
        }
        if f2 < 1.0 {
            return Ok(Some((x2.exp(), f2)));
        }
        if hi - lo <= scan.relative_tolerance {
            break;
        }
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - INVERSE_GOLDEN * (hi - lo);
            f1 = spectral_radius(x1.exp())?;
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + INVERSE_GOLDEN * (hi - lo);
            f2 = spectral_radius(x2.exp())?;
        }
    }
    Ok(None)
}

/// `x` rounded to `digits` significant figures.
pub fn round_sig(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let e = x.abs().log10().floor() as i32 - (digits - 1);
    let f = 10f64.powi(e.abs());
    if e >= 0 {
        (x / f).round() * f
    } else {
        (x * f).round() / f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn finds_and_refines_two_intervals() {
        // Stable on (0.02, 3) and (40, ∞): ρ − 1 changes sign there.
        let rho = |x: f64| -> Result<f64, Error> {
            Ok(if (0.02..3.0).contains(&x) || x > 40.0 {
                0.5
            } else {
                1.5
            })
        };
        let scan = ScanSettings::default();
        let iv = stable_intervals(rho, &scan).unwrap();
        assert_eq!(iv.len(), 2);
        assert_relative_eq!(iv[0].lower.unwrap().value, 0.02, max_relative = 1e-6);
        assert_relative_eq!(iv[0].upper.unwrap().value, 3.0, max_relative = 1e-6);
        assert_relative_eq!(iv[1].lower.unwrap().value, 40.0, max_relative = 1e-6);
        assert!(iv[1].upper.is_none());
        assert_eq!(iv[1].upper_or(&scan), 1e5);
        assert_relative_eq!(
            iv[0].geometric_centre(&scan),
            (0.06f64).sqrt(),
            max_relative = 1e-6
        );
    }

    /// A window of ratio 1.02, well inside one grid cell (ratio 1.12): found from the dip of
    /// ρ and refined at both edges.
    #[test]
    fn finds_a_window_narrower_than_the_grid() {
        let centre: f64 = 1.245;
        let rho = |x: f64| -> Result<f64, Error> {
            let l = (x / centre).ln();
            Ok(1.0 - 1e-3 + 10.0 * l * l)
        };
        let half_width = (1e-3f64 / 10.0).sqrt();
        let scan = ScanSettings::default();
        let iv = stable_intervals(rho, &scan).unwrap();
        assert_eq!(iv.len(), 1, "{iv:?}");
        assert_relative_eq!(
            iv[0].lower.unwrap().value,
            centre * (-half_width).exp(),
            max_relative = 2e-6
        );
        assert_relative_eq!(
            iv[0].upper.unwrap().value,
            centre * half_width.exp(),
            max_relative = 2e-6
        );
        // Without the dip (ρ ≥ 1 everywhere) nothing is reported.
        let above = |x: f64| -> Result<f64, Error> {
            let l = (x / centre).ln();
            Ok(1.0 + 1e-3 + 10.0 * l * l)
        };
        assert!(stable_intervals(above, &scan).unwrap().is_empty());
    }

    #[test]
    fn everywhere_unstable_gives_no_interval() {
        let iv = stable_intervals(|_| Ok(1.2), &ScanSettings::default()).unwrap();
        assert!(iv.is_empty());
    }

    #[test]
    fn rounds_to_significant_figures() {
        assert_eq!(round_sig(123_456.0, 3), 123_000.0);
        assert_eq!(round_sig(0.012_345, 3), 0.0123);
        assert_eq!(round_sig(-5.5555, 3), -5.56);
    }
}
