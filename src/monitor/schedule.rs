//! When an evaluation refits the spiral, and when it keeps the last fit.
//!
//! Evaluations come every `fit.refit_interval_s` of trace time, on a grid of that
//! interval (the first sample at or after each grid time), so they fall at the same
//! trace times however densely the samples come. The model comparison and the level
//! logic run at each. The step test and the spiral refit run at each while anything is
//! going on: no fit of this segment yet, a fit window shorter than twice
//! `fit.min_fit_s` (a young segment's trend is judged again at every evaluation, not
//! when sparse data happen to leave the fit), the level above normal, an increasing spiral,
//! a change point within `fit.min_fit_s`, and for `change.window_s` after the newest
//! data last left the fit (so that a step is still tested until it can be told). On a
//! quiet machine they run every `fit.quiet_refit_s`, and at once when the newest data
//! leave the last fit's projection by more than the noise. In between, the last fit
//! stands: it describes the data to within the noise, which is what was checked.

use num_complex::Complex64;

use super::event::{Level, Trend};
use super::fit::BasisWalk;
use super::machine::MachineState;
#[cfg(test)]
use super::time::evaluation_due;
use super::time::{secs, to_ns};
use crate::sample::StampNs;

/// Whether this evaluation of the segment started at `seg_start` may keep the last fit
/// (skip the step test and the refit). When the newest data have left the fit, the
/// machine is marked active for `change.window_s`.
pub(super) fn idle(m: &mut MachineState, seg_start: StampNs, now: StampNs) -> bool {
    let Some(f) = m
        .fit
        .finding
        .as_ref()
        .filter(|f| f.segment_start_ns == seg_start)
    else {
        return false;
    };
    if m.levels.level > Level::Normal
        || f.trend == Trend::IncreasingSpiral
        || f.measured.fit_window_s < 2.0 * m.config.fit.min_fit_s
        || secs(now.saturating_sub(f.stamp_ns)) >= m.config.fit.quiet_refit_s
        || m.fit.active_until_ns.is_some_and(|t| now < t)
        || m.detect
            .last_change_ns
            .is_some_and(|t| secs(now.saturating_sub(t)) < m.config.fit.min_fit_s)
    {
        return false;
    }
    // The probes the fit would take must be those of the last fit.
    let mut fitted = 0;
    for p in &m.probes {
        let in_fit = f.fits.iter().any(|pf| pf.probe == p.id);
        let usable = p.suspect.is_none() && p.history.samples() > 0;
        if in_fit != usable && (in_fit || p.history.samples() >= 8) {
            return false;
        }
        fitted += usize::from(in_fit);
    }
    if fitted != f.fits.len() {
        return false;
    }
    if residuals_agree(m, seg_start) {
        return true;
    }
    m.fit.active_until_ns = Some(now.saturating_add(to_ns(m.config.change.window_s)));
    false
}

/// Whether the bins newer than the last fit agree with its projection: their
/// chi-square (residuals over each probe's noise sigma of that fit, 2 degrees of
/// freedom per bin) stays under its mean plus five standard deviations and 10.
fn residuals_agree(m: &MachineState, seg_start: StampNs) -> bool {
    let Some(f) = m.fit.finding.as_ref() else {
        return false;
    };
    let mut chi2 = 0.0;
    let mut dof: f64 = 0.0;
    for pf in &f.fits {
        let Some(p) = m.probes.iter().find(|p| p.id == pf.probe) else {
            return false;
        };
        let Some(sigma) = m
            .detect
            .noise
            .iter()
            .find(|(id, _)| *id == pf.probe)
            .map(|n| n.1)
        else {
            return false;
        };
        if !(sigma > 0.0) {
            return false;
        }
        let s = Complex64::new(pf.s_per_s[0], pf.s_per_s[1]);
        let x = Complex64::new(pf.x_now_um_pp[0], pf.x_now_um_pp[1]);
        let v = Complex64::new(pf.velocity_um_pp_per_s[0], pf.velocity_um_pp_per_s[1]);
        let t_ref = secs(pf.t0_ns.saturating_sub(seg_start));
        let mut walk = BasisWalk::new(s);
        for b in p.history.newer_than(t_ref) {
            let h = (3.0 * b.tvar as f64).sqrt();
            let r = b.y() - (x + v * walk.next_value(b.t - t_ref, h));
            chi2 += r.norm_sqr() * b.n as f64 / (sigma * sigma);
            dof += 2.0;
        }
    }
    chi2 <= dof + 5.0 * (2.0 * dof).sqrt() + 10.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluations_fall_on_the_grid_whatever_the_sampling() {
        let s = 1_000_000_000;
        // 10 s samples: due at the first sample of each minute.
        let mut last = None;
        let mut at = Vec::new();
        for k in 0..30 {
            let t = 5 * s + k * 10 * s;
            if evaluation_due(last, t, 60.0) {
                at.push(t / s);
                last = Some(t);
            }
        }
        assert_eq!(at, vec![5, 65, 125, 185, 245]);
        // 60 s samples at the same offset: the same times.
        let mut last = None;
        let mut at60 = Vec::new();
        for k in 0..5 {
            let t = 5 * s + k * 60 * s;
            if evaluation_due(last, t, 60.0) {
                at60.push(t / s);
                last = Some(t);
            }
        }
        assert_eq!(at60, at);
        // A clock that goes back evaluates at once.
        assert!(evaluation_due(Some(100 * s), 50 * s, 60.0));
    }

    #[test]
    fn the_machine_kept_grid_time_agrees_with_the_division() {
        use crate::monitor::config::MachineConfig;
        let mut m = MachineState::new(MachineConfig::model_free("m", 3000.0), true);
        let s: i64 = 1_000_000_000;
        for (last, stamps) in [
            (
                Some(5 * s),
                vec![6 * s, 59 * s, 60 * s - 1, 60 * s, 61 * s, 4 * s],
            ),
            (Some(-7 * s), vec![-6 * s, -1, 0, 1]),
            (None, vec![0]),
            (Some(i64::MAX - 10), vec![i64::MAX - 5, i64::MAX]),
        ] {
            m.clock.last_eval_ns = last;
            for t in stamps {
                assert_eq!(
                    m.evaluation_due(t),
                    evaluation_due(last, t, m.config.fit.refit_interval_s),
                    "{last:?} {t}"
                );
            }
        }
    }
}
