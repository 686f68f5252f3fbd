//! The calibration workflow of the field study through the public RSM API: design a
//! Box–Behnken experiment over three DEM parameters, "run" it (a known response surface plus
//! noise stands in for the simulations), choose and fit the model, then find the parameters
//! that reproduce the measured angle of repose.

use dem_core::rsm::{
    fit, fit_summary, Criterion, Design, Factor, Goal, Model, ModelOrder, OptimalOptions,
    OptimizeOptions, ResponseSurface, RsmError,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn parameters() -> Vec<Factor> {
    vec![
        Factor::new("soil-soil static friction", 0.3, 0.9).unwrap(),
        Factor::new("soil-soil rolling friction", 0.05, 0.35).unwrap(),
        Factor::new("soil-soil restitution", 0.2, 0.6).unwrap(),
    ]
}

/// Angle of repose (degrees) as a known function of the natural parameters.
fn angle_of_repose(p: &[f64]) -> f64 {
    let (mu, mur, e) = (p[0], p[1], p[2]);
    18.0 + 14.0 * mu + 30.0 * mur - 3.0 * e - 6.0 * mu * mu - 40.0 * mur * mur + 10.0 * mu * mur
}

#[test]
fn calibrate_to_a_measured_angle_of_repose() {
    let design = Design::box_behnken(parameters(), 5).unwrap();
    assert_eq!(design.n_runs(), 17);
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let y: Vec<f64> = design
        .natural_runs()
        .iter()
        .map(|p| angle_of_repose(p) + 0.05 * (rng.random::<f64>() - 0.5))
        .collect();

    let summary = fit_summary(&design, &y, 0.05).unwrap();
    assert_eq!(summary.suggested, ModelOrder::Quadratic);

    let model = Model::quadratic(3).unwrap();
    let f = fit(&design, &model, &y).unwrap();
    assert!(f.stats.r_squared.unwrap() > 0.999);
    assert!(f.stats.pred_r_squared.unwrap() > 0.99);
    assert!(f.stats.adeq_precision.unwrap() > 4.0);
    assert!(f.anova.model.p_value.unwrap() < 1e-6);
    // The restitution-only interactions are absent from the truth: not significant.
    let ac = f.coefficients.iter().find(|c| c.name == "AC").unwrap();
    assert!(ac.p_value.unwrap() > 0.01);
    assert_eq!(ac.label, "soil-soil static friction*soil-soil restitution");
    // The natural-unit equation recovers the generating coefficients closely.
    let nat = f.natural_coefficients();
    let mur2 = nat.iter().find(|c| c.name == "B^2").unwrap();
    assert!((mur2.value + 40.0).abs() < 2.0, "{}", mur2.value);

    let target = 29.85;
    let best = f
        .surface
        .optimize(Goal::Target(target), &OptimizeOptions::default())
        .unwrap();
    assert!((best.prediction - target).abs() < 1e-8);
    assert!((angle_of_repose(&best.natural) - target).abs() < 0.1);
    for (v, p) in best.natural.iter().zip(parameters()) {
        assert!(p.low <= *v && *v <= p.high);
    }

    let grid = f.surface.surface_grid(0, 1, None, 21, 21).unwrap();
    assert_eq!(grid.z.shape(), (21, 21));
    let max = grid.z.max();
    let top = f
        .surface
        .optimize(Goal::Maximize, &OptimizeOptions::default())
        .unwrap();
    assert!(top.prediction >= max - 1e-9);
}

#[test]
fn published_coefficients_can_be_reused_without_raw_data() {
    // A study often publishes only the coded equation; the surface is rebuilt from it.
    let model = Model::from_names(2, &["A", "B", "AB", "A^2"]).unwrap();
    let s = ResponseSurface::new(
        parameters()[..2].to_vec(),
        model,
        vec![31.2, 2.4, 1.9, -0.6, -1.1],
    )
    .unwrap();
    assert!((s.predict(&[0.6, 0.2]).unwrap() - 31.2).abs() < 1e-12);
    let best = s
        .optimize(Goal::Target(29.85), &OptimizeOptions::default())
        .unwrap();
    assert!((best.prediction - 29.85).abs() < 1e-8);
}

#[test]
fn optimal_designs_for_a_calibration_budget() {
    let model = Model::quadratic(3).unwrap();
    for criterion in [Criterion::D, Criterion::I] {
        let opts = OptimalOptions {
            criterion,
            seed: 7,
            ..OptimalOptions::default()
        };
        let d = Design::optimal(parameters(), &model, 14, &opts).unwrap();
        assert_eq!(d.design.n_runs(), 14);
        assert!(fit(&d.design, &model, &[1.0; 14]).is_ok());
    }
    let err = Design::optimal(parameters(), &model, 9, &OptimalOptions::default()).unwrap_err();
    assert!(matches!(
        err,
        RsmError::TooFewRuns {
            runs: 9,
            terms: 10,
            ..
        }
    ));
}
