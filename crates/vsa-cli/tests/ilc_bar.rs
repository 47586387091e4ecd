//! Experiment 3 (D3.2.2 §4.7.3): learned at low and high stiffness without the bar, the
//! motion meets a 0.5 kg bar at 0.94 s.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::atomic::AtomicBool;

use vsa_cli::experiments::ilc::bar::impact;

#[test]
fn a_stiff_arm_pushes_the_bar_away_and_a_soft_one_yields() {
    let stop = AtomicBool::new(false);
    let soft = impact(0.0, 10, 200.0, Some(1.0), &stop).unwrap();
    let stiff = impact(0.44, 10, 200.0, Some(1.0), &stop).unwrap();
    println!("soft: {soft:?}\nstiff: {stiff:?}");
    // Both learned their motion first.
    for r in [&soft, &stiff] {
        let e: Vec<f64> = r.learning_error_rad.iter().map(|x| x.unwrap()).collect();
        assert!(e[e.len() - 1] < 0.3 * e[0], "{e:?}");
    }
    assert!(
        stiff.bar_travel_m >= 3.0 * soft.bar_travel_m,
        "stiff {} m vs soft {} m",
        stiff.bar_travel_m,
        soft.bar_travel_m
    );
    assert!(
        stiff.bar_travel_m > 0.005,
        "the stiff arm moved it: {stiff:?}"
    );
    let peak = |r: &vsa_cli::experiments::ilc::bar::ImpactReport| {
        r.peak_deflection_rad.iter().cloned().fold(0.0, f64::max)
    };
    assert!(
        peak(&soft) > peak(&stiff),
        "the soft arm yields: {soft:?} {stiff:?}"
    );
    let back = stiff.recovered_after_secs.expect("the stiff arm recovers");
    assert!(back <= 3.0, "{stiff:?}");
}
